// The evaluation (liwo-eval's report) and its JSON document (written with nlohmann-json): the keys in the order
// docs/evaluation.md lists them, non-finite numbers as null, invalid UTF-8 in paths replaced instead of thrown.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "liwo/tools/metrics.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

eval::Trajectory drive(double scale) {
  eval::Trajectory t;
  for (int i = 0; i <= 600; ++i) {  // 60 s at 10 Hz, 5 m/s with a slow turn
    const double a = 0.002 * i;
    eval::StampedPose s;
    s.t_s = 100.0 + 0.1 * i;
    s.p = scale * Eigen::Vector3d(250.0 * std::sin(a), 250.0 * (1.0 - std::cos(a)), 0.0);
    s.q = Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()));
    t.push_back(s);
  }
  return t;
}

TEST(Evaluate, ReportOfAScaledEstimate) {
  const eval::Trajectory gt = drive(1.0);
  eval::Trajectory est = drive(1.03);  // 3 % long
  for (auto& s : est) s.t_s += 0.05;   // sampled between the GT poses: interpolation needed
  eval::EvalOptions opt;
  opt.align = eval::AlignMode::kNone;
  const eval::EvalReport r = eval::evaluate(gt, est, opt);
  EXPECT_EQ(r.pairs.gt.size(), 600u);
  EXPECT_EQ(r.pairs.unmatched, 1u);             // the last estimate pose is after the GT
  EXPECT_NEAR(r.gt_length_m, 599 * 0.5, 0.01);  // 0.5 m per GT step over the matched 59.9 s
  EXPECT_EQ(r.segment_lengths_m, (std::vector<double>{10, 20, 30, 40, 50, 60, 70, 80}));
  // 3 %, plus the overshoot of segment ends to the next pose (< 0.5 m per segment; KITTI does the same).
  EXPECT_GT(r.drift.trans_pct, 3.0);
  EXPECT_LT(r.drift.trans_pct, 3.0 * (1.0 + 0.5 / 10.0));
  EXPECT_NEAR(r.drift.per_length.back().trans_pct, 3.0, 3.0 * 0.5 / 80.0);
  EXPECT_NEAR(r.rpe.trans_m.mean, 0.03 * 5.0, 1e-3);  // 5 m per second, 3 % of it
  eval::EvalOptions sim3 = opt;
  sim3.align = eval::AlignMode::kSim3;
  const eval::EvalReport s = eval::evaluate(gt, est, sim3);
  EXPECT_NEAR(s.ate.alignment.scale, 1.0 / 1.03, 1e-4);
  EXPECT_NEAR(s.drift.trans_pct, 0.0, 0.01);  // Sim(3) removes the scale error from the drift too
  EXPECT_LT(s.ate.trans_m.rmse, 0.01);

  const std::string j = eval::reportJson(r, "gt \"1\".tum", "est.tum");
  EXPECT_NE(j.find("\"gt\": \"gt \\\"1\\\".tum\""), std::string::npos);
  EXPECT_NE(j.find("\"align\": \"none\""), std::string::npos);
  EXPECT_NE(j.find("\"per_length\": ["), std::string::npos);
  EXPECT_NE(j.find("\"matched\": 600"), std::string::npos);
  EXPECT_EQ(j.find("nan"), std::string::npos);
}

std::vector<std::string> keysOf(const nlohmann::ordered_json& o) {
  std::vector<std::string> k;
  for (const auto& [key, value] : o.items()) k.push_back(key);
  return k;
}

TEST(ReportJson, KeysInTheDocumentedOrder) {
  eval::EvalOptions opt;
  opt.segment_lengths_m = {20, 40};
  const auto j =
      nlohmann::ordered_json::parse(eval::reportJson(eval::evaluate(drive(1.0), drive(1.01), opt), "g", "e"));
  using V = std::vector<std::string>;
  EXPECT_EQ(keysOf(j), (V{"inputs", "options", "alignment", "ate", "drift", "rpe"}));
  EXPECT_EQ(keysOf(j["inputs"]),
            (V{"gt", "est", "gt_poses", "est_poses", "matched", "unmatched", "duration_s", "gt_length_m"}));
  EXPECT_EQ(keysOf(j["options"]), (V{"align", "max_dt_s", "rpe_delta_s"}));
  EXPECT_EQ(keysOf(j["alignment"]), (V{"scale", "rotation", "translation_m"}));
  EXPECT_EQ(j["alignment"]["rotation"].size(), 3u);
  EXPECT_EQ(j["alignment"]["rotation"][2].size(), 3u);
  EXPECT_EQ(j["alignment"]["translation_m"].size(), 3u);
  const V stats{"count", "rmse", "mean", "median", "std", "min", "max"};
  for (const char* block : {"ate", "rpe"}) {
    EXPECT_EQ(keysOf(j[block]["trans_m"]), stats) << block;
    EXPECT_EQ(keysOf(j[block]["rot_deg"]), stats) << block;
  }
  EXPECT_EQ(keysOf(j["rpe"]), (V{"delta_s", "trans_m", "rot_deg"}));
  EXPECT_EQ(keysOf(j["drift"]), (V{"count", "trans_pct", "rot_deg_per_100m", "segment_lengths_m", "per_length"}));
  EXPECT_EQ(j["drift"]["segment_lengths_m"], nlohmann::ordered_json({20.0, 40.0}));
  ASSERT_EQ(j["drift"]["per_length"].size(), 2u);
  EXPECT_EQ(keysOf(j["drift"]["per_length"][0]), (V{"length_m", "count", "trans_pct", "rot_deg_per_100m"}));
  EXPECT_TRUE(j["inputs"]["matched"].is_number_unsigned());  // counts are integers, not 601.0
  EXPECT_EQ(j["inputs"]["matched"], 601);
}

TEST(ReportJson, NonFiniteNumbersAreNull) {
  // What the report relies on: nlohmann-json writes NaN and infinities as null (JSON has no NaN).
  EXPECT_EQ(nlohmann::json(std::numeric_limits<double>::quiet_NaN()).dump(), "null");
  EXPECT_EQ(nlohmann::json(INFINITY).dump(), "null");
  EXPECT_EQ(nlohmann::json(-INFINITY).dump(), "null");
  eval::EvalOptions opt;
  opt.segment_lengths_m = {1e6};  // longer than the path: no segment, the drift is NaN
  const std::string text = eval::reportJson(eval::evaluate(drive(1.0), drive(1.0), opt), "g", "e");
  EXPECT_EQ(text.find("nan"), std::string::npos);
  EXPECT_NE(text.find("\"trans_pct\": null"), std::string::npos) << text;
  const auto j = nlohmann::json::parse(text);
  EXPECT_TRUE(j["drift"]["trans_pct"].is_null());
  EXPECT_TRUE(j["drift"]["rot_deg_per_100m"].is_null());
  EXPECT_EQ(j["drift"]["count"], 0);
  EXPECT_TRUE(j["drift"]["per_length"].empty());
}

TEST(ReportJson, InvalidUtf8InPathsIsReplacedNotThrown) {
  const eval::EvalReport r = eval::evaluate(drive(1.0), drive(1.0), {});
  std::string text;
  ASSERT_NO_THROW(text = eval::reportJson(r, "gt\xff\xfe.tum", "caf\xc3\xa9\xe2\x82.tum"));
  const auto j = nlohmann::json::parse(text);                                    // valid JSON, valid UTF-8
  EXPECT_EQ(j["inputs"]["gt"], "gt\xef\xbf\xbd\xef\xbf\xbd.tum");                // each bad byte is U+FFFD
  EXPECT_EQ(j["inputs"]["est"].get<std::string>().rfind("caf\xc3\xa9", 0), 0u);  // valid UTF-8 kept
  const std::string escaped = eval::reportJson(r, "tab\tquote\"nl\n\x01", "e");
  EXPECT_NE(escaped.find(R"("gt": "tab\tquote\"nl\n\u0001")"), std::string::npos) << escaped;
}

TEST(Evaluate, DisjointTimesAreAnError) {
  eval::Trajectory est = drive(1.0);
  for (auto& s : est) s.t_s += 1000.0;
  try {
    eval::evaluate(drive(1.0), est, {});
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("only 0 of 601"), std::string::npos) << e.what();
  }
}

TEST(Evaluate, RealComma2k19GroundTruthUnderAKnownSim3) {
  LIWO_REQUIRE_SHARED_DATA(path, "comma2k19_rav4/ground_truth_enu.tum");
  const eval::Trajectory gt = eval::readTum(path);
  eval::Alignment warp;  // what a monocular or mis-scaled estimator in its own frame might report
  warp.R = Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.1, -0.2, 1.0).normalized()).toRotationMatrix();
  warp.t = Eigen::Vector3d(-30, 12, 4);
  warp.scale = 0.8;
  eval::Trajectory est;
  for (std::size_t i = 0; i < gt.size(); i += 2) est.push_back(gt[i]);  // 10 Hz of the 20 Hz poses
  est = eval::transformed(est, warp);
  eval::EvalOptions opt;
  opt.align = eval::AlignMode::kSim3;
  const eval::EvalReport r = eval::evaluate(gt, est, opt);
  EXPECT_EQ(r.pairs.unmatched, 0u);
  EXPECT_NEAR(r.ate.alignment.scale, 1.25, 1e-9);
  EXPECT_LT(r.ate.trans_m.rmse, 1e-6);
  EXPECT_LT(r.ate.rot_deg.max, 1e-6);
  EXPECT_LT(r.drift.trans_pct, 1e-6);
  EXPECT_EQ(r.segment_lengths_m, (std::vector<double>{100, 200, 300, 400, 500}));  // ~1 km: KITTI lengths that fit
  opt.align = eval::AlignMode::kSE3;
  // 0.8 scale = 20 % short, times (actual segment length / L): segments end at the next pose, <= 1.7 m further.
  const double se3_drift = eval::evaluate(gt, est, opt).drift.trans_pct;
  EXPECT_GE(se3_drift, 20.0 * 0.999);
  EXPECT_LT(se3_drift, 20.0 * (1.0 + 1.7 / 100.0));
}

}  // namespace
}  // namespace liwo
