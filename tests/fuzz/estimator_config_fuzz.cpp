// Fuzzes the estimator's YAML config (liwo-run --config, liwod's estimator section): any text either yields a
// config whose values the estimator can run with, or a std::runtime_error with a message. Never a crash.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "liwo/config/estimator_config_yaml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  liwo::EstimatorConfig c;
  try {
    c = liwo::config::parseEstimatorConfig(text, "fuzz.yaml");
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).empty()) std::abort();
    return 0;
  }
  // Accepted values must be usable: positive sizes, finite thresholds.
  if (!(c.preprocess.voxel_size_m > 0.0) || !(c.map.voxel_size_m > 0.0) || c.map.max_points_per_voxel == 0)
    std::abort();
  if (!std::isfinite(c.lidar.huber_m) || !(c.lidar.huber_m > 0.0)) std::abort();
  if (c.lidar.neighbours < c.lidar.min_neighbours) std::abort();
  if (c.solver.max_outer_iterations < 1 || c.solver.time_budget_ns < 0) std::abort();
  return 0;
}
