// The tiny JSON writer: escaping, numbers, structure, misuse detection; and the evaluation report it writes.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "liwo/tools/json.hpp"
#include "liwo/tools/metrics.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

TEST(Json, QuotesAndEscapes) {
  EXPECT_EQ(json::quote("plain"), "\"plain\"");
  EXPECT_EQ(json::quote("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(json::quote("l1\nl2\t\r\b\f"), "\"l1\\nl2\\t\\r\\b\\f\"");
  EXPECT_EQ(json::quote(std::string("\x01\x1f", 2)), "\"\\u0001\\u001f\"");
  EXPECT_EQ(json::quote(std::string("nul\0x", 5)), "\"nul\\u0000x\"");
  EXPECT_EQ(json::quote("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x9a\x97"),
            "\"caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x9a\x97\"");
  EXPECT_EQ(json::quote("bad\xff"), "\"bad\\ufffd\"");                  // not UTF-8
  EXPECT_EQ(json::quote("\xc0\xaf"), "\"\\ufffd\\ufffd\"");             // overlong '/'
  EXPECT_EQ(json::quote("\xed\xa0\x80"), "\"\\ufffd\\ufffd\\ufffd\"");  // a UTF-16 surrogate
  EXPECT_EQ(json::quote("\xe2\x82"), "\"\\ufffd\\ufffd\"");             // truncated sequence
}

TEST(Json, NumbersRoundTripAndNonFiniteIsNull) {
  EXPECT_EQ(json::number(0.1), "0.1");
  EXPECT_EQ(json::number(-2.0), "-2");
  EXPECT_EQ(std::stod(json::number(1.0 / 3.0)), 1.0 / 3.0);
  EXPECT_EQ(json::number(std::numeric_limits<double>::quiet_NaN()), "null");
  EXPECT_EQ(json::number(-INFINITY), "null");
}

TEST(Json, WriterStructure) {
  json::Writer w;
  w.beginObject();
  w.field("a", 1).field("b", "x");
  w.key("list").beginArray().value(1.5).value(true).null().beginObject().endObject().endArray();
  w.key("empty").beginArray().endArray();
  w.endObject();
  EXPECT_EQ(w.str(),
            "{\n  \"a\": 1,\n  \"b\": \"x\",\n  \"list\": [\n    1.5,\n    true,\n    null,\n    {}\n  ],\n"
            "  \"empty\": []\n}\n");
}

TEST(Json, WriterMisuseThrows) {
  json::Writer a;
  a.beginObject();
  EXPECT_THROW(a.value(1), std::logic_error);  // value without key
  EXPECT_THROW(a.endArray(), std::logic_error);
  EXPECT_THROW(a.str(), std::logic_error);  // still open
  json::Writer b;
  b.beginArray();
  EXPECT_THROW(b.key("k"), std::logic_error);
  json::Writer c;
  c.value(1);
  EXPECT_THROW(c.value(2), std::logic_error);
  EXPECT_THROW(json::Writer().str(), std::logic_error);
}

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
