// Calibration tables from the Velodyne user manuals (VLP-16 rev E, VLP-32C rev C, HDL-32E rev M): nominal
// values, identical for every unit of a model.
#include "liwo/drivers/velodyne_calibration.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <string>

namespace liwo::velodyne {
namespace {

constexpr std::array<double, 16> kVlp16ElevationDeg = {-15, 1, -13, 3,  -11, 5,  -9, 7,
                                                       -7,  9, -5,  11, -3,  13, -1, 15};

constexpr std::array<double, 32> kVlp32cElevationDeg = {
    -25,    -1,     -1.667, -15.639, -11.31, 0,      -0.667, -8.843, -7.254, 0.333,  -0.333,
    -6.148, -5.333, 1.333,  0.667,   -4,     -4.667, 1.667,  1,      -3.667, -3.333, 3.333,
    2.333,  -2.667, -3,     7,       4.667,  -2.333, -2,     15,     10.333, -1.333};

// VLP-32C lasers sit in four columns, so each has a fixed horizontal offset from the block azimuth.
constexpr std::array<double, 32> kVlp32cAzimuthOffsetDeg = {
    1.4, -4.2, 1.4, -1.4, 1.4, -1.4, 4.2, -1.4, 1.4, -4.2, 1.4, -1.4, 4.2, -1.4, 4.2, -1.4,
    1.4, -4.2, 1.4, -4.2, 4.2, -1.4, 1.4, -1.4, 1.4, -1.4, 1.4, -4.2, 4.2, -1.4, 1.4, -1.4};

constexpr std::array<double, 32> kHdl32eElevationDeg = {
    -30.67, -9.33,  -29.33, -8.00,  -28.00, -6.67,  -26.67, -5.33,  -25.33, -4.00,  -24.00,
    -2.67,  -22.67, -1.33,  -21.33, 0.00,   -20.00, 1.33,   -18.67, 2.67,   -17.33, 4.00,
    -16.00, 5.33,   -14.67, 6.67,   -13.33, 8.00,   -12.00, 9.33,   -10.67, 10.67};

// Firing timing in ns (manuals list microseconds: 2.304, 55.296, 1.152, 46.08).
constexpr int64_t kVlpFiringNs = 2304;
constexpr int64_t kVlpSequenceNs = 55296;
constexpr int64_t kHdlFiringNs = 1152;
constexpr int64_t kHdlSequenceNs = 46080;

bool validLaser(Model m, int laser) {
  return laser >= 0 && laser < lasersPerSequence(m);
}

template <size_t N>
std::array<int, N> ringsByElevation(const std::array<double, N>& elevation) {
  std::array<int, N> order{};
  for (size_t i = 0; i < N; ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return elevation[a] < elevation[b]; });
  std::array<int, N> ring{};
  for (size_t r = 0; r < N; ++r) ring[order[r]] = static_cast<int>(r);
  return ring;
}

}  // namespace

int lasersPerSequence(Model m) {
  return m == Model::VLP16 ? 16 : 32;
}
int sequencesPerPacket(Model m) {
  return m == Model::VLP16 ? 24 : 12;
}
int sequencesPerBlock(Model m) {
  return m == Model::VLP16 ? 2 : 1;
}

double laserElevationDeg(Model m, int laser) {
  if (!validLaser(m, laser)) return 0.0;
  switch (m) {
    case Model::VLP16:
      return kVlp16ElevationDeg[laser];
    case Model::VLP32C:
      return kVlp32cElevationDeg[laser];
    case Model::HDL32E:
      return kHdl32eElevationDeg[laser];
  }
  return 0.0;
}

double laserAzimuthOffsetDeg(Model m, int laser) {
  if (m != Model::VLP32C || !validLaser(m, laser)) return 0.0;
  return kVlp32cAzimuthOffsetDeg[laser];
}

int laserRing(Model m, int laser) {
  static const auto vlp16 = ringsByElevation(kVlp16ElevationDeg);
  static const auto vlp32c = ringsByElevation(kVlp32cElevationDeg);
  static const auto hdl32e = ringsByElevation(kHdl32eElevationDeg);
  if (!validLaser(m, laser)) return 0;
  switch (m) {
    case Model::VLP16:
      return vlp16[laser];
    case Model::VLP32C:
      return vlp32c[laser];
    case Model::HDL32E:
      return hdl32e[laser];
  }
  return 0;
}

int64_t laserFiringOffsetNs(Model m, int laser) {
  if (!validLaser(m, laser)) return 0;
  switch (m) {
    case Model::VLP16:
      return kVlpFiringNs * laser;
    case Model::VLP32C:
      return kVlpFiringNs * (laser / 2);  // lasers fire in pairs
    case Model::HDL32E:
      return kHdlFiringNs * laser;
  }
  return 0;
}

int64_t sequencePeriodNs(Model m) {
  return m == Model::HDL32E ? kHdlSequenceNs : kVlpSequenceNs;
}

int64_t firingOffsetNs(Model m, int sequence_in_packet, int laser) {
  return sequencePeriodNs(m) * sequence_in_packet + laserFiringOffsetNs(m, laser);
}

int firingsPerPacket(Model m, ReturnMode mode) {
  return mode == ReturnMode::Dual ? sequencesPerPacket(m) / 2 : sequencesPerPacket(m);
}

int64_t packetDurationNs(Model m, ReturnMode mode) {
  return firingsPerPacket(m, mode) * sequencePeriodNs(m);
}

// The VLP-32C reaches 200 m, beyond 65535 x 2 mm, so it counts 4 mm steps (confirmed on a real capture).
double distanceResolutionM(Model m) {
  return m == Model::VLP32C ? 0.004 : 0.002;
}

uint8_t productId(Model m) {
  switch (m) {
    case Model::VLP16:
      return 0x22;
    case Model::VLP32C:
      return 0x28;
    case Model::HDL32E:
      return 0x21;
  }
  return 0;
}

std::optional<Model> modelFromProductId(uint8_t id) {
  switch (id) {
    case 0x22:
      return Model::VLP16;
    case 0x28:
      return Model::VLP32C;
    case 0x21:
      return Model::HDL32E;
    default:
      return std::nullopt;
  }
}

uint8_t returnModeByte(ReturnMode r) {
  switch (r) {
    case ReturnMode::Strongest:
      return 0x37;
    case ReturnMode::Last:
      return 0x38;
    case ReturnMode::Dual:
      return 0x39;
  }
  return 0;
}

std::optional<ReturnMode> returnModeFromByte(uint8_t b) {
  switch (b) {
    case 0x37:
      return ReturnMode::Strongest;
    case 0x38:
      return ReturnMode::Last;
    case 0x39:
      return ReturnMode::Dual;
    default:
      return std::nullopt;
  }
}

std::string_view modelName(Model m) {
  switch (m) {
    case Model::VLP16:
      return "VLP-16";
    case Model::VLP32C:
      return "VLP-32C";
    case Model::HDL32E:
      return "HDL-32E";
  }
  return "?";
}

std::optional<Model> modelFromName(std::string_view name) {
  std::string key;
  for (char c : name)
    if (c != '-' && c != '_') key.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  if (key == "VLP16") return Model::VLP16;
  if (key == "VLP32C") return Model::VLP32C;
  if (key == "HDL32E" || key == "HDL32") return Model::HDL32E;
  return std::nullopt;
}

}  // namespace liwo::velodyne
