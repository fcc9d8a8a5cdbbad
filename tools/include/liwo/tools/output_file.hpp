#pragma once
// A binary output file that says which file failed: opening and the final flush throw std::runtime_error.
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace liwo::tools {

inline std::ofstream openOutputFile(const std::filesystem::path& p) {
  std::ofstream f(p, std::ios::binary);
  if (!f) throw std::runtime_error(p.string() + ": cannot open for writing");
  return f;
}

inline void closeOutputFile(std::ofstream& f, const std::filesystem::path& p) {
  f.flush();
  if (!f) throw std::runtime_error(p.string() + ": write failed");
}

}  // namespace liwo::tools
