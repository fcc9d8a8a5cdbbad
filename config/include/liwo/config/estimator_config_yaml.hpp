#pragma once
// EstimatorConfig from YAML. Every key is optional (defaults of estimator_config.hpp); unknown keys, wrong types
// and out-of-range values throw std::runtime_error naming the file and the full key, e.g.
//   "config/kitti.yaml: lidar.huber_m: must be > 0 (got -1)".
// Read by liwo-run (--config) and by liwod (its `estimator` section), so both accept exactly the same keys.
#include <filesystem>
#include <string>

#include "liwo/core/estimator_config.hpp"

namespace liwo::config {

EstimatorConfig loadEstimatorConfig(const std::filesystem::path& file);
// The same from YAML text; `name` is used in messages.
EstimatorConfig parseEstimatorConfig(const std::string& yaml_text, const std::string& name);

}  // namespace liwo::config
