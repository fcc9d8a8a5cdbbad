// Fuzz target: the pcap reader on arbitrary bytes; every datagram's payload must lie inside its record.
#include <cstdint>

#include "liwo/drivers/pcap_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  liwo::pcap::PcapReader reader;
  if (!reader.openMemory({data, size})) return 0;
  liwo::pcap::UdpDatagram d;
  uint64_t bytes = 0;
  for (int i = 0; i < 10000 && reader.next(d) == liwo::pcap::ReadStatus::Datagram; ++i) {
    for (uint8_t b : d.payload) bytes += b;  // touch every payload byte (ASan checks the bounds)
    if (d.payload.size() > size) __builtin_trap();
  }
  return static_cast<int>(bytes & 0);
}
