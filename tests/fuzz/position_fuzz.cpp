// Fuzzes the Velodyne position packet and the NMEA RMC parser it forwards: no read outside the packet, the
// sentence view stays inside the payload, and a parsed fix holds only finite, in-range values.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string_view>
#include <vector>

#include "liwo/drivers/nmea.hpp"
#include "liwo/drivers/velodyne_position.hpp"

namespace {

void checkFix(const liwo::nmea::RmcFix& f) {
  if (!std::isfinite(f.second) || !std::isfinite(f.latitude_deg) || !std::isfinite(f.longitude_deg) ||
      !std::isfinite(f.speed_mps) || !std::isfinite(f.course_deg))
    std::abort();
  if (std::abs(f.latitude_deg) > 90.0 || std::abs(f.longitude_deg) > 180.0) std::abort();
  if (f.hour < 0 || f.hour > 23 || f.minute < 0 || f.minute > 59 || f.second < 0.0 || f.second >= 61.0)
    std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  liwo::nmea::Error err = liwo::nmea::Error::None;
  if (const auto fix = liwo::nmea::parseRmc(text, &err)) {
    if (err != liwo::nmea::Error::None) std::abort();
    checkFix(*fix);
  } else if (err == liwo::nmea::Error::None) {
    std::abort();  // a refusal must say why
  }
  // The same bytes as a position packet: exactly 512 bytes are required, so pad or cut a copy too.
  const auto packet = liwo::velodyne::parsePositionPacket({data, size});
  if (packet.has_value() != (size == 512)) std::abort();
  std::vector<uint8_t> sized(data, data + std::min<size_t>(size, 512));
  sized.resize(512, 0);
  if (const auto p = liwo::velodyne::parsePositionPacket(sized)) {
    const char* lo = reinterpret_cast<const char*>(sized.data());
    if (!p->nmea.empty() && (p->nmea.data() < lo || p->nmea.data() + p->nmea.size() > lo + sized.size()))
      std::abort();
    if (p->timestamp_us >= 3'600'000'000u && p->rmc) std::abort();
    if (p->rmc) checkFix(*p->rmc);
  } else {
    std::abort();
  }
  return 0;
}
