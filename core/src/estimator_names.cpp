// The names of the estimator's enums, for logs, CSVs, configs and the status topic.
#include "liwo/core/estimator.hpp"

namespace liwo {

std::string_view solverBackendName(SolverBackend b) {
  return b == SolverBackend::kLm ? "lm" : "ceres";
}

std::optional<SolverBackend> parseSolverBackend(std::string_view name) {
  if (name == "ceres") return SolverBackend::kCeres;
  if (name == "lm") return SolverBackend::kLm;
  return std::nullopt;
}

std::string_view statusName(EstimatorStatus s) {
  switch (s) {
    case EstimatorStatus::kInitialising:
      return "initialising";
    case EstimatorStatus::kTracking:
      return "tracking";
    case EstimatorStatus::kDegraded:
      return "degraded";
  }
  return "unknown";
}

std::string_view rejectReasonName(SweepRejectReason r) {
  switch (r) {
    case SweepRejectReason::kNone:
      return "none";
    case SweepRejectReason::kEmptySweep:
      return "empty sweep";
    case SweepRejectReason::kTooFewPoints:
      return "too few valid points";
    case SweepRejectReason::kBadInterval:
      return "bad sweep interval";
    case SweepRejectReason::kNonMonotonic:
      return "non-monotonic sweep time";
    case SweepRejectReason::kSolverFailure:
      return "solver failure";
    case SweepRejectReason::kWaitingForInit:
      return "waiting for static initialisation";
  }
  return "unknown";
}

}  // namespace liwo
