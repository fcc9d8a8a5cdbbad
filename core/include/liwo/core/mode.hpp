#pragma once
// Which sensors the estimator fuses. Every mode must run: liwo never requires wheels or an IMU to exist.
//   lidar: point-to-plane + consistency only (LiDAR-only BA, the paper's ablation "1").
//   lio:   + IMU preintegration rows (alpha, beta, gamma, ba, bg; no eta).
//   liwo:  + eta rows, wheel velocity (eq. 12) and wheel yaw-rate residuals.
#include <optional>
#include <string_view>

namespace liwo {

enum class Mode { kLidar, kLio, kLiwo };

inline std::string_view modeName(Mode m) {
  switch (m) {
    case Mode::kLidar:
      return "lidar";
    case Mode::kLio:
      return "lio";
    case Mode::kLiwo:
      return "liwo";
  }
  return "unknown";
}

inline std::optional<Mode> parseMode(std::string_view s) {
  if (s == "lidar") return Mode::kLidar;
  if (s == "lio") return Mode::kLio;
  if (s == "liwo") return Mode::kLiwo;
  return std::nullopt;
}

inline bool usesImu(Mode m) {
  return m != Mode::kLidar;
}
inline bool usesWheel(Mode m) {
  return m == Mode::kLiwo;
}

}  // namespace liwo
