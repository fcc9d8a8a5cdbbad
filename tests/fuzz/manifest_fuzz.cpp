// Fuzzes the recording manifest loader (liwo-run, liwo-replay and the importers read manifests users send):
// any text either loads into a manifest with in-range values or throws ManifestError naming the problem.
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "liwo/tools/recording.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("liwo-manifest-fuzz-" + std::to_string(getpid()) + ".yaml");
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const liwo::RecordingManifest m = liwo::loadManifest(file);
    if (m.lidar.port == 0 || m.imu.port == 0) std::abort();
    const double g = m.gravity_mps2.norm();
    if (!(g >= 9.7 && g <= 9.9)) std::abort();
  } catch (const liwo::ManifestError& e) {
    if (std::string(e.what()).empty()) std::abort();
  }
  return 0;
}
