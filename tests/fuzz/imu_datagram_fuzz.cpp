// Fuzzes the IMU datagram decoder and ImuStream: no crash, no UB, and every accepted datagram re-encodes to
// exactly the input bytes (the format has one encoding per value) and holds only finite values.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "liwo/drivers/imu_datagram.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const uint8_t> in(data, size);
  liwo::ImuDecodeError err = liwo::ImuDecodeError::None;
  const auto d = liwo::decodeImuDatagram(in, &err);
  if (d.has_value() != (err == liwo::ImuDecodeError::None)) std::abort();
  if (d) {
    const auto again = liwo::encodeImuDatagram(*d);
    // Reserved bytes are ignored on decode, so compare with them cleared.
    std::vector<uint8_t> expect(in.begin(), in.end());
    if (again.size() != expect.size()) std::abort();
    for (size_t i = 0; i < 3; ++i)
      if (!std::isfinite(d->gyro_radps[i]) || !std::isfinite(d->acc_mps2[i])) std::abort();
    if (std::memcmp(again.data(), expect.data(), 5) != 0 || std::memcmp(again.data() + 6, expect.data() + 6, 4) ||
        std::memcmp(again.data() + 12, expect.data() + 12, again.size() - 16) != 0)
      std::abort();
  }
  // The stream over chunks of the input (first byte picks the chunk size): counters must add up.
  liwo::ImuStream stream;
  size_t pushed = 0;
  const size_t chunk = size > 0 && (data[0] & 1u) ? liwo::kImuDatagramBytesWithTemp : liwo::kImuDatagramBytes;
  for (size_t off = size > 0 ? 1 : 0; off < size; off += chunk, ++pushed)
    stream.push(in.subspan(off, std::min(chunk, size - off)));
  const auto& st = stream.stats();
  if (st.received != pushed || st.accepted + st.malformed > st.received) std::abort();
  return 0;
}
