#include "liwo/core/estimator.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <optional>
#include <span>

#include "ceres_backend.hpp"
#include "liwo/core/consistency_factor.hpp"
#include "liwo/core/imu_odometer_factor.hpp"
#include "liwo/core/inertial_terms.hpp"
#include "liwo/core/interpolation.hpp"
#include "liwo/core/lm_solver.hpp"
#include "liwo/core/manifold.hpp"
#include "liwo/core/map_insertion.hpp"
#include "liwo/core/motion_prior_factor.hpp"
#include "liwo/core/point_to_plane.hpp"
#include "liwo/core/prediction.hpp"
#include "liwo/core/preintegration.hpp"
#include "liwo/core/preprocessing.hpp"
#include "liwo/core/so3.hpp"
#include "liwo/core/sweep_check.hpp"
#include "liwo/core/wheel_calibration.hpp"
#include "liwo/core/wheel_observation.hpp"
#include "liwo/core/wheel_slip.hpp"
#include "liwo/core/wheel_velocity_factor.hpp"
#include "liwo/core/wheel_yaw_rate_factor.hpp"

namespace liwo {
namespace {

// A keypoint ready for residuals: the return in the IMU frame and its fraction of the sweep.
struct Keypoint {
  Eigen::Vector3d y;
  double alpha;
};

struct Association {
  std::size_t keypoint;
  Eigen::Vector3d normal;
  double d;
  double weight;
};

// The plane found for a keypoint in an earlier outer round, and where the keypoint was then.
struct CachedPlane {
  Eigen::Vector3d query_w;
  Eigen::Vector3d normal;
  double d;
  double weight;
  bool usable;  // the search found a plane that passed the neighbour count and planarity checks
};

Eigen::Isometry3d poseOf(const StateBlocks& s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Map<const Eigen::Quaterniond>(s.q).normalized().toRotationMatrix();
  T.translation() = Eigen::Map<const Eigen::Vector3d>(s.p);
  return T;
}

Eigen::Isometry3d poseOf(const NavState& s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = s.q.normalized().toRotationMatrix();
  T.translation() = s.p;
  return T;
}

bool finiteBlocks(const StateBlocks& s) {
  for (double v : s.p)
    if (!std::isfinite(v)) return false;
  for (double v : s.q)
    if (!std::isfinite(v)) return false;
  return true;
}

// World point of a keypoint for the current estimate (lerp + slerp, eq. 3).
Eigen::Vector3d toWorld(const Keypoint& k, const Eigen::Vector3d& pb, const Eigen::Quaterniond& qb,
                        const Eigen::Vector3d& pe, const Eigen::Quaterniond& qe) {
  const Eigen::Quaterniond q = qb.slerp(k.alpha, qe);
  return q * k.y + (1.0 - k.alpha) * pb + k.alpha * pe;
}

}  // namespace

// Everything processSweep needs per sweep, kept across sweeps so that a warm estimator does not allocate.
struct Estimator::Workspace {
  explicit Workspace(const EstimatorConfig& cfg) : points({}, cfg.lidar.huber_m), inertial_terms(lm) {
    const std::size_t max_keys = cfg.preprocess.max_keypoints > 0 ? cfg.preprocess.max_keypoints : 4096;
    keys.reserve(max_keys);
    kps.reserve(max_keys);
    assoc.reserve(max_keys);
    planes.reserve(max_keys);
    points.reserve(max_keys);
    lm.reserveRows(max_keys);
    nbrs.reserve(cfg.lidar.neighbours);
    wheel_scaled.reserve(10000);  // the wheel FIFO's bound
  }
  std::vector<Point> down, keys;
  std::vector<Keypoint> kps;
  std::vector<Association> assoc;
  std::vector<CachedPlane> planes;
  std::vector<Eigen::Vector3d> nbrs, pts_w;
  std::vector<WheelSample> wheel_scaled;  // liwo: the buffered wheel samples at the calibrated scale
  InertialTermsConfig inertial;           // cfg.inertial with the calibrated track
  Preintegration preint;
  // LM backend: the problem and the factor objects its residual blocks point at.
  LmProblem lm;
  PointToPlaneBatchFactor points;
  ConsistencyFactor lidar_consistency{NavState{}, Matrix15d::Identity()};
  MotionPriorFactor motion_prior{Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity(), 1.0, 1.0};
  LmInertialTerms inertial_terms;
};

namespace {
// The static initialisation as configured; in liwo mode it may also start while driving (wheels give v).
StaticInitConfig staticInitConfig(const EstimatorConfig& cfg) {
  StaticInitConfig c = cfg.static_init;
  c.allow_moving = c.allow_moving || cfg.mode == Mode::kLiwo;
  c.T_imu_wheel = cfg.extrinsics.T_imu_wheel;
  return c;
}
}  // namespace

Estimator::Estimator(const EstimatorConfig& cfg, Clock now_ns)
    : cfg_(cfg),
      now_ns_(std::move(now_ns)),
      map_(cfg.map),
      wheel_cal_(cfg.wheel_calibration),
      static_init_(staticInitConfig(cfg)),
      ws_(std::make_unique<Workspace>(cfg)) {
  cfg_.inertial.noise = cfg_.preintegration.noise;  // one source for every noise figure (estimator_config.hpp)
}
Estimator::~Estimator() = default;

void Estimator::addImu(const ImuSample& s) {
  const bool finite = s.gyro_radps.allFinite() && s.acc_mps2.allFinite();
  if (!finite || (!imu_.empty() && s.t_ns <= imu_.back().t_ns)) {
    ++counters_.imu_rejected;
    return;
  }
  imu_.push_back(s);
  if (usesImu(cfg_.mode) && !initialised_) static_init_.addImu(s);
  // Bounded memory while no sweep consumes them (lidar mode, or LiDAR silent): keep about the last 10 s at 1 kHz.
  while (imu_.size() > 10000) imu_.pop_front();
}

void Estimator::addWheel(const WheelSample& s) {
  if (!std::isfinite(s.left_mps) || !std::isfinite(s.right_mps) ||
      (!wheel_.empty() && s.t_ns <= wheel_.back().t_ns)) {
    ++counters_.wheel_rejected;
    return;
  }
  wheel_.push_back(s);
  if (usesImu(cfg_.mode) && !initialised_) static_init_.addWheel(s);
  while (wheel_.size() > 10000) wheel_.pop_front();
}

SweepResult Estimator::reject(SweepResult r, SweepRejectReason reason) {
  r.accepted = false;
  r.reason = reason;
  r.status = status_;
  ++counters_.sweeps_rejected;
  switch (reason) {
    case SweepRejectReason::kEmptySweep:
      ++counters_.rejected_empty;
      break;
    case SweepRejectReason::kTooFewPoints:
      ++counters_.rejected_too_few_points;
      break;
    case SweepRejectReason::kBadInterval:
      ++counters_.rejected_bad_interval;
      break;
    case SweepRejectReason::kNonMonotonic:
      ++counters_.rejected_non_monotonic;
      break;
    case SweepRejectReason::kSolverFailure:
      ++counters_.solver_failures;
      break;
    case SweepRejectReason::kWaitingForInit:
      ++counters_.rejected_waiting_for_init;
      break;
    case SweepRejectReason::kNone:
      break;
  }
  r.report.total_ns = now() - r.report.total_ns;
  return r;
}

SweepResult Estimator::processSweep(const Sweep& sweep) {
  SweepResult res;
  SweepReport& rep = res.report;
  const int64_t t_start = now();
  rep.total_ns = t_start;  // turned into a duration on return
  rep.seq = sweep.seq;
  rep.t_end_ns = sweep.t_end_ns;
  rep.input_points = sweep.points.size();

  // --- input guards ---
  if (sweep.points.empty()) return reject(res, SweepRejectReason::kEmptySweep);
  int64_t span_ns = sweep.t_end_ns - sweep.t_begin_ns;
  if (span_ns <= 0 || span_ns > cfg_.guard.max_sweep_duration_ns)
    return reject(res, SweepRejectReason::kBadInterval);
  if (initialised_ && sweep.t_end_ns <= last_end_.t_ns) return reject(res, SweepRejectReason::kNonMonotonic);
  const bool inertial = usesImu(cfg_.mode);
  const Mode terms_mode = wheelTermsMode(cfg_.mode, wheel_slip_, cfg_.wheel_slip);  // lio while the wheel slips
  if (inertial && !initialised_ && static_init_.status() != StaticInitStatus::kDone)
    return reject(res, SweepRejectReason::kWaitingForInit);
  // With an IMU the sweep's state interval starts at the previous end (the preintegration window, Sec. IV-A.2).
  const int64_t t_b_ns = inertial && initialised_ ? last_end_.t_ns : sweep.t_begin_ns;

  // --- pre-processing (Sec. IV-A.1) ---
  Workspace& ws = *ws_;
  PreprocessCounts pc;
  std::vector<Point>& down = ws.down;
  downsampleSweep(sweep, cfg_.preprocess, &pc, down);
  rep.invalid_points = pc.invalid;
  rep.out_of_range_points = pc.out_of_range;
  rep.out_of_time_points = pc.out_of_time;
  rep.downsampled_points = pc.kept;
  counters_.invalid_points += pc.invalid;
  if (down.size() < cfg_.guard.min_points) {
    rep.preprocess_ns = now() - t_start;
    return reject(res, SweepRejectReason::kTooFewPoints);
  }
  std::vector<Point>& keys = ws.keys;
  gridSubsample(down, cfg_.preprocess.keypoint_voxel_m, cfg_.preprocess.max_keypoints, keys);
  rep.keypoints = keys.size();
  const Eigen::Isometry3d& T_il = cfg_.extrinsics.T_imu_lidar;
  span_ns = sweep.t_end_ns - t_b_ns;
  const double inv_span = 1.0 / static_cast<double>(span_ns);
  const auto alphaOf = [&](int64_t t) { return std::clamp(static_cast<double>(t - t_b_ns) * inv_span, 0.0, 1.0); };
  std::vector<Keypoint>& kps = ws.kps;
  kps.clear();
  for (const Point& p : keys) kps.push_back({T_il * p.xyz(), alphaOf(p.t_ns)});
  rep.preprocess_ns = now() - t_start;

  // Deskew the sweep with `st` and add it to the map if the viewpoint moved enough since the last sweep added
  // (map_insertion.hpp); far voxels are dropped either way.
  const auto addToMap = [&](const SweepState& st, const std::vector<Point>& points) {
    const int64_t t0 = now();
    const Eigen::Isometry3d T_end = poseOf(st.end);
    if (have_map_pose_ && !viewpointChanged(map_pose_, T_end, cfg_.map_insertion)) {
      map_.removeFarVoxels(st.end.p);
      rep.map_points = map_.numPoints();
      rep.map_update_ns = now() - t0;
      return;
    }
    map_pose_ = T_end;
    have_map_pose_ = true;
    rep.map_inserted = true;
    std::vector<Eigen::Vector3d>& pts_w = ws.pts_w;
    pts_w.clear();
    const Eigen::Isometry3d Tb = poseOf(st.begin), Te = poseOf(st.end);
    const Eigen::Quaterniond qb(Tb.linear()), qe(Te.linear());
    for (const Point& p : points) {
      pts_w.push_back(toWorld({T_il * p.xyz(), alphaOf(p.t_ns)}, Tb.translation(), qb, Te.translation(), qe));
    }
    map_.addPoints(pts_w);
    map_.removeFarVoxels(st.end.p);
    rep.map_points = map_.numPoints();
    rep.map_update_ns = now() - t0;
  };

  // --- first sweep: the world frame is the LiDAR frame at the start (Sec. III-A) ---
  if (!initialised_) {
    NavState x;
    if (inertial) {  // gravity-aligned world at the IMU, from the standstill (yaw 0)
      const StaticInitResult& si = *static_init_.result();
      x = si.state;
      gravity_w_ = si.gravity_w;
      cfg_.inertial.gravity_w = si.gravity_w;
    } else {
      const Eigen::Isometry3d T_w_imu = T_il.inverse();
      x.p = T_w_imu.translation();
      x.q = Eigen::Quaterniond(T_w_imu.linear()).normalized();
    }
    x.t_ns = sweep.t_end_ns;
    res.state.begin = x;
    res.state.begin.t_ns = sweep.t_begin_ns;
    // A moving start: the sweep was taken over span_ns of constant velocity (zero after a standstill).
    res.state.begin.p = x.p - x.v * (1e-9 * static_cast<double>(span_ns));
    res.state.end = x;
    // The map waits for the vehicle to move before it takes another sweep (map_insertion.hpp), so the first
    // sweep goes in on a finer grid: as dense as a standstill's repeated sweeps used to make it.
    if (cfg_.map_insertion.first_sweep_voxel_m > 0.0 &&
        cfg_.map_insertion.first_sweep_voxel_m < cfg_.preprocess.voxel_size_m) {
      PreprocessConfig fine = cfg_.preprocess;
      fine.voxel_size_m = cfg_.map_insertion.first_sweep_voxel_m;
      addToMap(res.state, downsampleSweep(sweep, fine, nullptr));
    } else {
      addToMap(res.state, down);
    }
    last_end_ = x;
    have_prev_end_ = false;
    initialised_ = true;
    status_ = EstimatorStatus::kInitialising;
    res.accepted = true;
    res.status = status_;
    res.covariance_end = Eigen::Matrix<double, 6, 6>::Identity() * 1e-6;
    ++counters_.sweeps_accepted;
    rep.total_ns = now() - t_start;
    return res;
  }

  // --- prediction (lidar mode: constant velocity of the last sweep-to-sweep motion; eq. 7 for x_b) ---
  const int64_t gap_ns = sweep.t_begin_ns - last_end_.t_ns;
  if (gap_ns > cfg_.guard.max_time_gap_ns) {
    rep.time_jump = true;
    ++counters_.time_jumps;
    have_prev_end_ = false;  // the last motion says nothing about motion after a long gap
  }
  // liwo: the wheels as calibrated so far (the raw samples stay in wheel_ for the calibration's own update).
  std::span<const WheelSample> wheel = wheel_.span();
  if (usesWheel(cfg_.mode) && cfg_.wheel_calibration.enabled) {
    ws.wheel_scaled.clear();
    for (const WheelSample& w : wheel) ws.wheel_scaled.push_back(wheel_cal_.scale().apply(w));
    wheel = ws.wheel_scaled;
  }
  InertialTermsConfig& inertial_cfg = ws.inertial;
  inertial_cfg = cfg_.inertial;
  inertial_cfg.track_width_m = wheel_cal_.trackWidthM(cfg_.inertial.track_width_m);
  // lio / liwo: preintegrate [last end, sweep end] and predict with eqs. 7-8.
  Preintegration* preint = nullptr;
  if (inertial) {
    ws.preint.reset(imu_.span(), wheel, last_end_.t_ns, sweep.t_end_ns, last_end_.ba, last_end_.bg,
                    cfg_.extrinsics.T_imu_wheel, cfg_.preintegration);
    if (ws.preint.stats().valid && ws.preint.stats().imu_steps > 0) {
      preint = &ws.preint;
    } else {
      ++counters_.sweeps_without_imu;
    }
  }
  SweepState pred;
  pred.begin = last_end_;
  pred.begin.t_ns = t_b_ns;
  pred.end = last_end_;
  pred.end.t_ns = sweep.t_end_ns;
  Eigen::Vector3d cv_dp = Eigen::Vector3d::Zero();  // predicted begin->end motion, in the begin frame
  Eigen::Quaterniond cv_dq = Eigen::Quaterniond::Identity();
  bool have_cv = false;  // lidar mode: the prediction is a constant-velocity one (not just the last pose)
  if (preint) {
    pred = predictSweep(last_end_, *preint, gravity_w_, usesWheel(terms_mode));
  } else if (have_prev_end_ && last_end_.t_ns > prev_end_.t_ns) {
    const Eigen::Isometry3d T_rel = poseOf(prev_end_).inverse() * poseOf(last_end_);
    const double dt_prev = static_cast<double>(last_end_.t_ns - prev_end_.t_ns);
    const auto scaled = [&](double k) {  // T_rel^k on SE(3), approximated by scaling translation and angle
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = so3::exp(k * so3::log(T_rel.linear()));
      T.translation() = k * T_rel.translation();
      return T;
    };
    const Eigen::Isometry3d T_b = poseOf(last_end_) * scaled(static_cast<double>(gap_ns) / dt_prev);
    const Eigen::Isometry3d T_be = scaled(static_cast<double>(span_ns) / dt_prev);
    const Eigen::Isometry3d T_e = T_b * T_be;
    pred.begin.p = T_b.translation();
    pred.begin.q = Eigen::Quaterniond(T_b.linear()).normalized();
    pred.end.p = T_e.translation();
    pred.end.q = Eigen::Quaterniond(T_e.linear()).normalized();
    cv_dp = T_be.translation();
    cv_dq = Eigen::Quaterniond(T_be.linear()).normalized();
    have_cv = true;
  }

  // --- BA over (x_b, x_e) with re-association (Sec. IV-C.2) ---
  StateBlocks b = StateBlocks::fromState(pred.begin), e = StateBlocks::fromState(pred.end);
  double cv_sigma_p = cfg_.lidar_mode.cv_sigma_p_m, cv_sigma_q = cfg_.lidar_mode.cv_sigma_q_rad;
  const Matrix15d cons_cov = consistencyCovariance(cfg_.lidar_mode.consistency_sigma_p_m,
                                                   cfg_.lidar_mode.consistency_sigma_q_rad, 1.0, 1.0, 1.0);
  const LidarResidualConfig& lc = cfg_.lidar;
  const double inv_sigma_l = 1.0 / std::sqrt(lc.point_variance_m2);
  const int64_t deadline_ns = cfg_.solver.time_budget_ns > 0 ? t_start + cfg_.solver.time_budget_ns : 0;
  std::vector<Association>& assoc = ws.assoc;
  assoc.clear();
  std::vector<Eigen::Vector3d>& nbrs = ws.nbrs;
  std::vector<CachedPlane>& planes = ws.planes;
  planes.assign(kps.size(), CachedPlane{});
  const double reuse2 = lc.reuse_plane_within_m * lc.reuse_plane_within_m;
  const bool use_lm = cfg_.solver.backend == SolverBackend::kLm;
  std::unique_ptr<ceres::Problem> problem;  // Ceres backend: the last round's problem, for the covariance
  LmProblem& lm = ws.lm;
  bool have_lm_problem = false;
  // One solve over the current associations; true if the time budget stopped it.
  const auto solveRoundCeres = [&]() -> bool {
    problem = std::make_unique<ceres::Problem>();
    problem->AddParameterBlock(b.p, 3);
    problem->AddParameterBlock(b.q, 4, new RightQuaternionManifold);
    problem->AddParameterBlock(e.p, 3);
    problem->AddParameterBlock(e.q, 4, new RightQuaternionManifold);
    if (!assoc.empty()) {  // one Ceres block for all points (same cost as per-point blocks with HuberLoss)
      std::vector<PointPlaneTerm> terms;
      terms.reserve(assoc.size());
      for (const Association& a : assoc)
        terms.push_back({kps[a.keypoint].y, kps[a.keypoint].alpha, a.normal, a.d, a.weight * inv_sigma_l});
      problem->AddResidualBlock(new PointToPlaneBatchFactor(std::move(terms), lc.huber_m), nullptr, b.p, b.q, e.p,
                                e.q);
    }
    if (inertial) {  // consistency + IMU-odometer (+ wheel) residuals over the full states (eqs. 11-13)
      addInertialWheelResiduals(*problem, b, e, last_end_, preint, wheelAt(wheel, b.t_ns), wheelAt(wheel, e.t_ns),
                                terms_mode, inertial_cfg);
      if (!preint) {  // nothing constrains the end velocity and biases: hold them
        for (double* blk : {e.v, e.ba, e.bg})
          if (problem->HasParameterBlock(blk)) problem->SetParameterBlockConstant(blk);
      }
    } else {
      problem->AddResidualBlock(new ConsistencyFactor(last_end_, cons_cov), nullptr, b.p, b.q, b.v, b.ba, b.bg);
      problem->SetParameterBlockConstant(b.v);
      problem->SetParameterBlockConstant(b.ba);
      problem->SetParameterBlockConstant(b.bg);
      problem->AddResidualBlock(new MotionPriorFactor(cv_dp, cv_dq, cv_sigma_p, cv_sigma_q), nullptr, b.p, b.q,
                                e.p, e.q);
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    so.max_num_iterations = cfg_.solver.max_solver_iterations;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    BudgetCallback budget(now_ns_, deadline_ns);
    so.callbacks.push_back(&budget);
    ceres::Solver::Summary summary;
    ceres::Solve(so, problem.get(), &summary);
    rep.solver_iterations += static_cast<int>(summary.iterations.size()) - 1;
    rep.final_cost = summary.final_cost;
    return budget.hit;
  };
  // The same round with the LM backend: the same terms, on factor objects reset in place (no allocation).
  const auto solveRoundLm = [&]() -> bool {
    lm.clear();
    if (!assoc.empty()) {
      ws.points.clear();
      for (const Association& a : assoc)
        ws.points.add({kps[a.keypoint].y, kps[a.keypoint].alpha, a.normal, a.d, a.weight * inv_sigma_l});
      lm.add(&ws.points, nullptr, {LmBlock::kPb, LmBlock::kQb, LmBlock::kPe, LmBlock::kQe});
    }
    if (inertial) {
      addInertialWheelTerms(ws.inertial_terms, b, e, last_end_, preint, wheelAt(wheel, b.t_ns),
                            wheelAt(wheel, e.t_ns), terms_mode, inertial_cfg);
      if (!preint) {  // nothing constrains the end velocity and biases: hold them
        lm.setConstant(LmBlock::kVe);
        lm.setConstant(LmBlock::kBae);
        lm.setConstant(LmBlock::kBge);
      }
    } else {
      ws.lidar_consistency.reset(last_end_, cons_cov);
      lm.add(&ws.lidar_consistency, nullptr,
             {LmBlock::kPb, LmBlock::kQb, LmBlock::kVb, LmBlock::kBab, LmBlock::kBgb});
      lm.setConstant(LmBlock::kVb);
      lm.setConstant(LmBlock::kBab);
      lm.setConstant(LmBlock::kBgb);
      ws.motion_prior.reset(cv_dp, cv_dq, cv_sigma_p, cv_sigma_q);
      lm.add(&ws.motion_prior, nullptr, {LmBlock::kPb, LmBlock::kQb, LmBlock::kPe, LmBlock::kQe});
    }
    LmOptions o;
    o.max_iterations = cfg_.solver.max_solver_iterations;
    o.clock = &now_ns_;
    o.deadline_ns = deadline_ns;
    const LmSummary sm = lm.solve(b, e, o);
    rep.solver_iterations += sm.iterations;
    rep.final_cost = sm.final_cost;
    return sm.budget_hit;
  };

  // The outer rounds from the current (b, e); false if the solver produced a non-finite state.
  const auto solveOuterRounds = [&]() -> bool {
    for (int outer = 0; outer < cfg_.solver.max_outer_iterations; ++outer) {
      if (outer > 0 && deadline_ns > 0 && now() > deadline_ns) {
        rep.budget_exceeded = true;
        break;
      }
      // Association: plane of the 20 nearest map points around each keypoint's current world position.
      const int64_t ta = now();
      const Eigen::Vector3d pb(b.p), pe(e.p);
      const Eigen::Quaterniond qb(Eigen::Map<const Eigen::Quaterniond>(b.q)),
          qe(Eigen::Map<const Eigen::Quaterniond>(e.q));
      assoc.clear();
      for (std::size_t i = 0; i < kps.size(); ++i) {
        const Eigen::Vector3d pw = toWorld(kps[i], pb, qb, pe, qe);
        CachedPlane& c = planes[i];
        // A keypoint that moved less than reuse_plane_within_m since its last search keeps that plane: its 20
        // neighbours (map points >= min spacing apart) would be nearly the same set.
        if (outer == 0 || (pw - c.query_w).squaredNorm() > reuse2) {
          c.query_w = pw;
          c.usable = false;
          if (map_.nearest(pw, lc.neighbours, &nbrs) < lc.min_neighbours) continue;
          const PlaneFit plane = fitPlane(nbrs.data(), nbrs.size());
          if (!plane.valid || plane.planarity < lc.min_planarity) continue;
          if (lc.max_plane_thickness_m > 0.0 && plane.thickness_m > lc.max_plane_thickness_m) continue;
          c = {pw, plane.normal, plane.d, std::pow(plane.planarity, lc.planarity_power), true};
        }
        if (!c.usable || std::abs(c.normal.dot(pw) + c.d) > lc.max_plane_distance_m) continue;
        assoc.push_back({i, c.normal, c.d, c.weight});
      }
      rep.associate_ns += now() - ta;
      rep.residuals = assoc.size();
      rep.outer_iterations = outer + 1;

      const int64_t ts = now();
      const StateBlocks e_before = e;
      bool budget_hit = false;
      if (use_lm) {
        budget_hit = solveRoundLm();
        have_lm_problem = true;
      } else {
        budget_hit = solveRoundCeres();
      }
      rep.solve_ns += now() - ts;
      if (!finiteBlocks(b) || !finiteBlocks(e) || !b.toState().v.allFinite() || !e.toState().v.allFinite())
        return false;
      if (budget_hit) {
        rep.budget_exceeded = true;
        break;
      }
      const Eigen::Isometry3d dT = poseOf(e_before).inverse() * poseOf(e);
      if (dT.translation().norm() < cfg_.solver.converged_translation_m &&
          so3::log(dT.linear()).norm() < cfg_.solver.converged_rotation_rad)
        break;
    }
    return true;
  };
  if (!solveOuterRounds()) return reject(res, SweepRejectReason::kSolverFailure);
  // Lidar mode: a solution far from the constant-velocity prediction is re-solved from the prediction with a
  // tight motion prior, and kept out of the map (sweep_check.hpp).
  bool retried = false;
  if (!inertial && have_cv) {
    const SweepCheck chk = checkAgainstPrediction(poseOf(pred.end), poseOf(e), cfg_.lidar_mode.check);
    rep.prediction_deviation_m = chk.translation_m;
    if (!chk.plausible) {
      retried = true;
      rep.sweep_retried = true;
      ++counters_.sweeps_retried;
      b = StateBlocks::fromState(pred.begin);
      e = StateBlocks::fromState(pred.end);
      cv_sigma_p = cfg_.lidar_mode.check.retry_sigma_p_m;
      cv_sigma_q = cfg_.lidar_mode.check.retry_sigma_q_rad;
      if (!solveOuterRounds()) return reject(res, SweepRejectReason::kSolverFailure);
    }
  }
  if (rep.budget_exceeded) ++counters_.budget_stops;

  // --- covariance of the end pose: (J^T J)^-1 of the last problem over [p_b, θ_b, p_e, θ_e] ---
  const int64_t tc = now();
  if (problem) {
    res.covariance_end = ceresEndCovariance(*problem, b, e, res.covariance_end);
  } else if (have_lm_problem) {
    Matrix30d H;
    Vector30d g;
    double cost = 0.0;
    Eigen::Matrix<double, 6, 6> P;
    if (lm.linearize(b, e, H, g, cost) && endPoseCovariance(H, lm.freeBlocks(), &P)) res.covariance_end = P;
  }
  rep.solve_ns += now() - tc;

  // --- degeneracy: LiDAR information in translation, in equivalent perfect planes ---
  Eigen::Matrix3d info_t = Eigen::Matrix3d::Zero();
  for (const Association& a : assoc) info_t.noalias() += a.weight * a.weight * a.normal * a.normal.transpose();
  rep.degeneracy_min_eigenvalue = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(info_t).eigenvalues()(0);

  // --- outputs, then deskew with the optimised states and update the map (Sec. IV-D) ---
  res.state.begin = b.toState();
  res.state.end = e.toState();
  if (usesWheel(cfg_.mode) && preint) {  // slip test of the wheel against the solution (wheel_slip.hpp)
    SweepYaw yaw;  // the gyro's turn about the wheel z axis over the sweep, at the solved bias
    yaw.t_begin_ns = preint->tBeginNs();
    yaw.t_end_ns = preint->tEndNs();
    yaw.gyro_yaw_rad =
        preint->T_imu_wheel().linear().col(2).dot(so3::logQ(preint->delta().correctedGamma(res.state.end.bg)));
    yaw.valid = preint->stats().valid;
    const WheelSlipCheck slip = checkWheelSlip(wheel_slip_, res.state.end, wheel, preint->gyroAtEnd(),
                                               preint->T_imu_wheel(), inertial_cfg, cfg_.wheel_slip, yaw);
    rep.wheel_chi2 = slip.chi2;
    rep.wheel_yaw_chi2 = slip.yaw_chi2;
    rep.wheel_slip = slip.slipping;
    if (slip.slipping) ++counters_.wheel_slip_sweeps;
    // Wheel calibration from the map-anchored travel (wheel_observation.hpp). Not while slipping (the wheels lie),
    // nor in a LiDAR-degenerate sweep (then nothing but the wheels observes the travel).
    WheelCalibrationObservation obs;
    const bool lidar_ok = rep.residuals >= lc.min_residuals &&
                          rep.degeneracy_min_eigenvalue >= cfg_.solver.degenerate_min_eigenvalue;
    if (lidar_ok && !slip.slipping && terms_mode == Mode::kLiwo) {
      obs = wheelCalibrationObservation(last_end_, res.state.end, *preint, yaw.gyro_yaw_rad, wheel_.span(),
                                        cfg_.inertial.track_width_m, cfg_.preintegration.max_wheel_gap_ns);
    }
    wheel_cal_.update(obs);
  }
  rep.wheel_scale_left = wheel_cal_.scale().left;
  rep.wheel_scale_right = wheel_cal_.scale().right;
  rep.wheel_track_scale = wheel_cal_.scale().track;
  rep.wheel_calibration_converged = wheel_cal_.converged();
  if (!inertial)
    res.state.begin.v = res.state.end.v =
        (res.state.end.p - last_end_.p) / (1e-9 * static_cast<double>(sweep.t_end_ns - last_end_.t_ns));
  if (retried) {  // an uncertain pose: keep the sweep out of the map
    map_.removeFarVoxels(res.state.end.p);
    rep.map_points = map_.numPoints();
  } else {
    addToMap(res.state, down);
  }
  prev_end_ = last_end_;
  have_prev_end_ = true;
  last_end_ = res.state.end;
  // IMU/wheel samples older than the new window start (with 1 s of margin for interpolation) are no longer needed.
  while (imu_.size() > 2 && imu_[1].t_ns < last_end_.t_ns - 1'000'000'000) imu_.pop_front();
  while (wheel_.size() > 2 && wheel_[1].t_ns < last_end_.t_ns - 1'000'000'000) wheel_.pop_front();
  const bool degraded =
      rep.residuals < lc.min_residuals || rep.degeneracy_min_eigenvalue < cfg_.solver.degenerate_min_eigenvalue;
  status_ = degraded ? EstimatorStatus::kDegraded : EstimatorStatus::kTracking;
  if (degraded) ++counters_.degraded_sweeps;
  ++counters_.sweeps_accepted;
  res.accepted = true;
  res.status = status_;
  rep.total_ns = now() - t_start;
  return res;
}

}  // namespace liwo
