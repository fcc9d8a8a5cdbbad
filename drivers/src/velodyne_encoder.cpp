#include "liwo/drivers/velodyne_encoder.hpp"

#include <algorithm>
#include <cmath>

namespace liwo::velodyne {
namespace {

void put16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v & 0xFF);
  p[1] = static_cast<uint8_t>(v >> 8);
}
void put32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>((v >> (8 * i)) & 0xFF);
}

uint16_t azimuthCounts(double deg) {
  long counts = std::lround(deg * 100.0) % 36000;
  if (counts < 0) counts += 36000;
  return static_cast<uint16_t>(counts);
}

uint16_t rangeCounts(float range_m, double resolution_m) {
  if (!(range_m > 0.f)) return 0;  // also rejects NaN
  const double counts = std::round(range_m / resolution_m);
  return counts >= 1.0 && counts <= 65535.0 ? static_cast<uint16_t>(counts) : 0;
}

}  // namespace

PacketEncoder::PacketEncoder(Model model, ReturnMode mode)
    : model_(model), mode_(mode), calls_per_packet_(sequencesPerPacket(model)) {}

bool PacketEncoder::add(const FiringSequence& sequence, uint32_t packet_timestamp_us,
                        std::array<uint8_t, 1206>& packet) {
  if (count_ == 0) {
    buffer_.fill(0);
    timestamp_us_ = packet_timestamp_us;
  }
  const int spb = sequencesPerBlock(model_);
  const int lasers = lasersPerSequence(model_);
  int block = 0, half = 0;
  if (mode_ == ReturnMode::Dual) {
    const int firing = count_ / 2, ret = count_ % 2;  // ret 0 = last (first block), 1 = strongest
    block = 2 * (firing / spb) + ret;
    half = firing % spb;
  } else {
    block = count_ / spb;
    half = count_ % spb;
  }
  uint8_t* b = buffer_.data() + block * 100;
  if (half == 0) {
    put16(b, kBlockFlag);
    put16(b + 2, azimuthCounts(sequence.azimuth_deg));
  }
  const double res = distanceResolutionM(model_);
  for (int l = 0; l < lasers; ++l) {
    uint8_t* ch = b + 4 + 3 * (half * lasers + l);
    put16(ch, rangeCounts(sequence.range_m[l], res));
    ch[2] = sequence.intensity[l];
  }
  if (++count_ < calls_per_packet_) return false;
  put32(buffer_.data() + 1200, timestamp_us_);
  buffer_[1204] = returnModeByte(mode_);
  buffer_[1205] = productId(model_);
  packet = buffer_;
  count_ = 0;
  return true;
}

std::array<uint8_t, 512> encodePositionPacket(uint32_t timestamp_us, std::string_view nmea_sentence,
                                              uint8_t pps_status) {
  std::array<uint8_t, 512> packet{};
  put32(packet.data() + 198, timestamp_us);
  packet[202] = pps_status;
  const size_t n = std::min(nmea_sentence.size(), packet.size() - 206 - 1);  // keep a terminating zero
  std::copy_n(nmea_sentence.begin(), n, packet.begin() + 206);
  return packet;
}

}  // namespace liwo::velodyne
