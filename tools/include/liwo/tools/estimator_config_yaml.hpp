#pragma once
// The estimator's YAML reader lives in liwo_config (config/include/liwo/config/estimator_config_yaml.hpp); this
// header keeps the tools' old spelling liwo::tools::loadEstimatorConfig working for the tools that still use it.
#include "liwo/config/estimator_config_yaml.hpp"

namespace liwo::tools {

using liwo::config::loadEstimatorConfig;
using liwo::config::parseEstimatorConfig;

}  // namespace liwo::tools
