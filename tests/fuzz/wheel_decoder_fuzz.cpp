// Fuzzes the CAN wheel decoder (the path from a hostile bus to the estimator): a stream of frames built from
// the input feeds pulse and speed decoders of the liwo DBC. Every sample that comes out must be finite, within
// the plausibility limit, and later than the previous one (but for a counted clock reset); the counters must add
// up.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <optional>

#include "liwo/drivers/dbc.hpp"
#include "liwo/drivers/wheel_decoder.hpp"

namespace {

const liwo::DbcDatabase& database() {
  static const liwo::DbcDatabase db = liwo::loadDbc(LIWO_SOURCE_DIR "/config/dbc/liwo_wheel.dbc");
  return db;
}

liwo::WheelDecoderConfig pulseConfig(bool checked) {
  liwo::WheelDecoderConfig c;
  c.message_name = "WHEEL_PULSES";
  c.left_signal = "PULSE_RL";
  c.right_signal = "PULSE_RR";
  c.kind = liwo::WheelSignalKind::PulseCounter;
  c.ticks_per_rev = 96;
  c.left_diameter_m = c.right_diameter_m = 0.65;
  if (checked) {
    c.counter_signal = "COUNTER";
    c.checksum_signal = "CHECKSUM";
    c.checksum = liwo::WheelChecksumKind::LiwoSum8;
  }
  return c;
}

liwo::WheelDecoderConfig speedConfig() {
  liwo::WheelDecoderConfig c;
  c.message_name = "WHEEL_SPEEDS_BE";
  c.left_signal = "SPEED_RL";
  c.right_signal = "SPEED_RR";
  c.kind = liwo::WheelSignalKind::Speed;
  c.unit = liwo::WheelSpeedUnit::Kmh;
  c.counter_signal = "COUNTER";
  return c;
}

struct Checked {
  liwo::WheelDecoder decoder;
  std::optional<int64_t> last_t;
  int64_t backwards_at_last = 0;
  void push(const liwo::CanFrame& f) {
    if (!decoder.matches(f)) return;
    const auto s = decoder.push(f);
    if (!s) return;
    const double lim = decoder.config().max_speed_mps;
    if (!std::isfinite(s->left_mps) || !std::isfinite(s->right_mps)) std::abort();
    if (std::abs(s->left_mps) > lim || std::abs(s->right_mps) > lim) std::abort();
    // Strictly later than the previous sample, unless the decoder saw the clock go back and restarted (a
    // sensor clock reset); the estimator rejects such samples itself, counted.
    const int64_t backwards = decoder.stats().time_backwards;
    if (last_t && s->t_ns <= *last_t && backwards == backwards_at_last) std::abort();
    backwards_at_last = backwards;
    last_t = s->t_ns;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Checked decoders[] = {{liwo::WheelDecoder(database(), pulseConfig(false)), {}, 0},
                        {liwo::WheelDecoder(database(), pulseConfig(true)), {}, 0},
                        {liwo::WheelDecoder(database(), speedConfig()), {}, 0}};
  // Record: [id selector][len][dt_lo][dt_hi] + 8 payload bytes; dt in 0.1 ms, signed, so time may go back.
  constexpr size_t kRecord = 12;
  int64_t t_ns = 1'000'000'000;
  int64_t frames = 0;
  for (size_t off = 0; off + kRecord <= size; off += kRecord, ++frames) {
    const uint8_t* r = data + off;
    liwo::CanFrame f;
    f.id = (r[0] & 1u) ? 0x4A1u : 0x4A0u;
    f.extended = (r[0] & 0x80u) != 0;
    f.rtr = (r[0] & 0x40u) != 0;
    f.len = static_cast<uint8_t>(r[1] % 9);
    int16_t dt = 0;
    std::memcpy(&dt, r + 2, 2);
    t_ns += static_cast<int64_t>(dt) * 100'000;
    f.t_ns = t_ns;
    std::memcpy(f.data.data(), r + 4, 8);
    for (auto& d : decoders) d.push(f);
  }
  for (const auto& d : decoders) {
    const auto& st = d.decoder.stats();
    if (st.frames > frames || st.samples > st.frames || st.checksum_errors > st.checksums_seen) std::abort();
  }
  return 0;
}
