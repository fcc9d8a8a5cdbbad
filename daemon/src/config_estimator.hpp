#pragma once
// The `estimator` section of liwod's config and how the rest of the file maps onto EstimatorConfig (internal).
#include <yaml-cpp/yaml.h>

#include <liwo/daemon/config.hpp>
#include <vector>

namespace liwo::daemon {

// Fills cfg.estimator from root["estimator"] (may be absent) and the top-level mode, extrinsics, noise and
// deadline. Problems are appended to `errors` with keys like "estimator.solver.time_budget_s".
void readEstimatorSection(const YAML::Node& root, Config& cfg, std::vector<ConfigError>& errors);

}  // namespace liwo::daemon
