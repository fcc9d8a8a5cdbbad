// Fuzz target: any bytes as a liwod config file. The loader must never crash, hang or throw; it either
// accepts or returns errors that name a problem.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <liwo/daemon/config.hpp>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const liwo::daemon::ConfigResult r = liwo::daemon::parseConfig(text, std::filesystem::temp_directory_path());
  if (!r.ok()) {
    for (const auto& e : r.errors)
      if (e.problem.empty()) std::abort();  // every error must say what is wrong
  }
  return 0;
}
