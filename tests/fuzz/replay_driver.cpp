// Runs a libFuzzer target without libFuzzer: every file of the kept corpus, then deterministic mutations of
// each (bit flips, truncations, extensions, random bytes), so the fuzz targets also run as ordinary tests.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

void runOne(const std::vector<uint8_t>& input) {
  // Copy into an exactly sized heap buffer so ASan sees reads one past the end.
  std::vector<uint8_t> exact(input);
  LLVMFuzzerTestOneInput(exact.empty() ? nullptr : exact.data(), exact.size());
}

void mutateAndRun(const std::vector<uint8_t>& seed, std::mt19937& rng, int rounds) {
  for (int r = 0; r < rounds; ++r) {
    std::vector<uint8_t> m = seed;
    switch (rng() % 5) {
      case 0:
        if (!m.empty()) m[rng() % m.size()] ^= static_cast<uint8_t>(1u << (rng() % 8));
        break;
      case 1:
        if (!m.empty()) m.resize(rng() % m.size());
        break;
      case 2:
        for (int i = 0, n = static_cast<int>(rng() % 64); i < n; ++i) m.push_back(static_cast<uint8_t>(rng()));
        break;
      case 3:
        for (int i = 0, n = static_cast<int>(rng() % 16); i < n && !m.empty(); ++i)
          m[rng() % m.size()] = static_cast<uint8_t>(rng());
        break;
      default:
        m.assign(rng() % 2048, 0);
        for (auto& b : m) b = static_cast<uint8_t>(rng());
        break;
    }
    runOne(m);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::mt19937 rng(12345);
  std::vector<std::vector<uint8_t>> seeds;
  for (int i = 1; i < argc; ++i) {
    const std::filesystem::path p(argv[i]);
    std::vector<std::filesystem::path> files;
    if (std::filesystem::is_directory(p)) {
      for (const auto& e : std::filesystem::directory_iterator(p))
        if (e.is_regular_file()) files.push_back(e.path());
    } else if (std::filesystem::exists(p)) {
      files.push_back(p);
    }
    for (const auto& f : files) {
      std::ifstream in(f, std::ios::binary);
      seeds.emplace_back(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
  }
  seeds.emplace_back();  // the empty input
  for (const auto& s : seeds) {
    runOne(s);
    mutateAndRun(s, rng, 2000);
  }
  std::printf("replayed %zu corpus inputs with 2000 mutations each\n", seeds.size());
  return 0;
}
