#pragma once
// Our own reader and writer of classic pcap files holding UDP datagrams (LiDAR captures, liwo-record output).
// Reader: microsecond and nanosecond magics in either byte order; link types Ethernet (1, with up to two
// 802.1Q/802.1ad VLAN tags), raw IPv4 (101), Linux cooked SLL (113) and SLL2 (276); IPv4 + UDP only, other frames
// and IP fragments are skipped and counted. Malformed files give an error naming the byte offset; never a crash.
// Writer: Ethernet/IPv4/UDP frames with a valid IP header checksum, nanosecond magic. Records are written to the
// file only whole, at flush(), so a crash leaves a valid file up to the last flush.
#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

namespace liwo::pcap {

struct UdpDatagram {
  int64_t t_ns = 0;                 // capture time, ns since the Unix epoch
  uint32_t src_ip = 0, dst_ip = 0;  // host byte order: 192.168.1.201 = 0xC0A801C9
  uint16_t src_port = 0, dst_port = 0;
  std::span<const uint8_t> payload;  // valid until the next call to next()
};

enum class ReadStatus { Datagram, End, Error };

struct ReaderStats {
  uint64_t records = 0;
  uint64_t datagrams = 0;
  uint64_t skipped_non_udp = 0;  // not IPv4/UDP (ARP, IPv6, TCP, ...)
  uint64_t skipped_fragments = 0;
  uint64_t skipped_malformed = 0;  // inconsistent IP/UDP headers inside a well-formed record
};

class PcapReader {
 public:
  PcapReader() = default;
  ~PcapReader();
  PcapReader(const PcapReader&) = delete;
  PcapReader& operator=(const PcapReader&) = delete;

  bool open(const std::string& path);               // false: see error()
  bool openMemory(std::span<const uint8_t> bytes);  // the bytes must outlive the reader
  // Next UDP datagram; End at a clean end of file; Error (see error()) on a truncated or corrupt file.
  ReadStatus next(UdpDatagram& out);

  const std::string& error() const { return error_; }
  uint32_t linkType() const { return link_type_; }
  bool nanosecond() const { return nanosecond_; }
  const ReaderStats& stats() const { return stats_; }

 private:
  size_t readBytes(uint8_t* dst, size_t n);
  bool readHeader();
  bool fail(const std::string& what, uint64_t offset);
  bool parseFrame(std::span<const uint8_t> frame, UdpDatagram& out);

  std::FILE* file_ = nullptr;
  std::span<const uint8_t> memory_;
  uint64_t offset_ = 0;  // bytes consumed so far
  bool swapped_ = false;
  bool nanosecond_ = false;
  bool failed_ = false;
  uint32_t link_type_ = 0;
  uint32_t snaplen_ = 0;
  std::string error_;
  std::vector<uint8_t> record_;
  ReaderStats stats_;
};

struct Endpoint {
  uint32_t ip = 0;  // host byte order
  uint16_t port = 0;
};

class PcapWriter {
 public:
  PcapWriter() = default;
  ~PcapWriter();  // flushes and closes
  PcapWriter(const PcapWriter&) = delete;
  PcapWriter& operator=(const PcapWriter&) = delete;

  // Creates/truncates the file and writes the global header at once. flush_bytes: buffered bytes that trigger
  // an automatic flush (0: flush after every datagram).
  bool open(const std::string& path, size_t flush_bytes = 64 * 1024);
  bool write(int64_t t_ns, Endpoint src, Endpoint dst, std::span<const uint8_t> payload);
  bool flush();
  void close();
  bool isOpen() const { return fd_ >= 0; }
  const std::string& error() const { return error_; }
  uint64_t datagrams() const { return datagrams_; }

 private:
  int fd_ = -1;
  size_t flush_bytes_ = 0;
  uint64_t datagrams_ = 0;
  uint16_t ip_id_ = 0;
  std::vector<uint8_t> pending_;
  std::string error_;
};

// Parses dotted IPv4 text ("192.168.1.201") into host byte order; false on bad text.
bool parseIpv4(const std::string& text, uint32_t& ip);
std::string formatIpv4(uint32_t ip);
// RFC 1071 ones' complement checksum (of an IPv4 header: 0 when the header's checksum field is correct).
uint16_t internetChecksum(std::span<const uint8_t> bytes);

}  // namespace liwo::pcap
