#include "liwo/drivers/pcap_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace liwo::pcap {
namespace {

constexpr uint32_t kMagicUs = 0xA1B2C3D4;
constexpr uint32_t kMagicNs = 0xA1B23C4D;
constexpr uint32_t kLinkEthernet = 1;
constexpr uint32_t kLinkRawIp = 101;
constexpr uint32_t kLinkSll = 113;
constexpr uint32_t kLinkSll2 = 276;
constexpr uint32_t kMaxRecordBytes = 256 * 1024;  // larger than any real snaplen; bigger means corruption
constexpr size_t kEthernetBytes = 14;
constexpr size_t kIpBytes = 20;
constexpr size_t kUdpBytes = 8;

uint32_t swap32(uint32_t v) {
  return __builtin_bswap32(v);
}
uint32_t rd32(const uint8_t* p, bool swapped) {
  uint32_t v = 0;
  std::memcpy(&v, p, 4);
  return swapped ? swap32(v) : v;
}
uint16_t be16(const uint8_t* p) {
  return static_cast<uint16_t>((p[0] << 8) | p[1]);
}
uint32_t be32(const uint8_t* p) {
  return (static_cast<uint32_t>(p[0]) << 24) | (static_cast<uint32_t>(p[1]) << 16) |
         (static_cast<uint32_t>(p[2]) << 8) | p[3];
}
void putBe16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v >> 8);
  p[1] = static_cast<uint8_t>(v & 0xFF);
}
void putBe32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (24 - 8 * i));
}
void putLe32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
void putLe16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v & 0xFF);
  p[1] = static_cast<uint8_t>(v >> 8);
}

}  // namespace

uint16_t internetChecksum(std::span<const uint8_t> bytes) {
  uint32_t sum = 0;
  size_t i = 0;
  for (; i + 1 < bytes.size(); i += 2) sum += static_cast<uint32_t>((bytes[i] << 8) | bytes[i + 1]);
  if (i < bytes.size()) sum += static_cast<uint32_t>(bytes[i] << 8);
  while (sum >> 16) sum = (sum & 0xFFFF) + (sum >> 16);
  return static_cast<uint16_t>(~sum & 0xFFFF);
}

bool parseIpv4(const std::string& text, uint32_t& ip) {
  uint32_t value = 0;
  int parts = 0;
  size_t i = 0;
  while (parts < 4) {
    if (i >= text.size() || text[i] < '0' || text[i] > '9') return false;
    uint32_t octet = 0;
    int digits = 0;
    while (i < text.size() && text[i] >= '0' && text[i] <= '9' && digits < 4) {
      octet = octet * 10 + static_cast<uint32_t>(text[i] - '0');
      ++i;
      ++digits;
    }
    if (octet > 255) return false;
    value = (value << 8) | octet;
    ++parts;
    if (parts < 4) {
      if (i >= text.size() || text[i] != '.') return false;
      ++i;
    }
  }
  if (i != text.size()) return false;
  ip = value;
  return true;
}

std::string formatIpv4(uint32_t ip) {
  return std::to_string(ip >> 24) + "." + std::to_string((ip >> 16) & 0xFF) + "." +
         std::to_string((ip >> 8) & 0xFF) + "." + std::to_string(ip & 0xFF);
}

// ---------------------------------------------------------------------------------------------------- reader

PcapReader::~PcapReader() {
  if (file_) std::fclose(file_);
}

bool PcapReader::fail(const std::string& what, uint64_t offset) {
  failed_ = true;
  error_ = what + " at byte offset " + std::to_string(offset);
  return false;
}

size_t PcapReader::readBytes(uint8_t* dst, size_t n) {
  size_t got = 0;
  if (file_) {
    got = std::fread(dst, 1, n, file_);
  } else {
    const uint64_t left = memory_.size() > offset_ ? memory_.size() - offset_ : 0;
    got = n < left ? n : static_cast<size_t>(left);
    if (got > 0) std::memcpy(dst, memory_.data() + offset_, got);
  }
  offset_ += got;
  return got;
}

bool PcapReader::open(const std::string& path) {
  if (file_) std::fclose(file_);
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) {
    failed_ = true;
    error_ = "cannot open " + path + ": " + std::strerror(errno);
    return false;
  }
  return readHeader();
}

bool PcapReader::openMemory(std::span<const uint8_t> bytes) {
  if (file_) std::fclose(file_);
  file_ = nullptr;
  memory_ = bytes;
  return readHeader();
}

bool PcapReader::readHeader() {
  offset_ = 0;
  failed_ = false;
  error_.clear();
  stats_ = {};
  uint8_t h[24];
  const size_t got = readBytes(h, sizeof h);
  if (got < 4) return fail("file too short for a pcap magic number", got);
  uint32_t magic = 0;
  std::memcpy(&magic, h, 4);
  if (magic == kMagicUs || magic == kMagicNs) {
    swapped_ = false;
  } else if (swap32(magic) == kMagicUs || swap32(magic) == kMagicNs) {
    swapped_ = true;
    magic = swap32(magic);
  } else {
    return fail("not a classic pcap file (bad magic; pcapng is not supported)", 0);
  }
  nanosecond_ = magic == kMagicNs;
  if (got < sizeof h) return fail("truncated pcap global header", got);
  uint16_t major = 0;
  std::memcpy(&major, h + 4, 2);
  if (swapped_) major = __builtin_bswap16(major);
  if (major != 2) return fail("unsupported pcap major version " + std::to_string(major), 4);
  snaplen_ = rd32(h + 16, swapped_);
  link_type_ = rd32(h + 20, swapped_) & 0x0FFFFFFF;  // upper bits may carry FCS information
  if (link_type_ != kLinkEthernet && link_type_ != kLinkRawIp && link_type_ != kLinkSll && link_type_ != kLinkSll2)
    return fail("unsupported link type " + std::to_string(link_type_), 20);
  return true;
}

ReadStatus PcapReader::next(UdpDatagram& out) {
  if (failed_ || (!file_ && memory_.empty())) return ReadStatus::Error;
  while (true) {
    const uint64_t record_offset = offset_;
    uint8_t h[16];
    const size_t got = readBytes(h, sizeof h);
    if (got == 0) return ReadStatus::End;
    if (got < sizeof h) {
      fail("truncated record header", record_offset);
      return ReadStatus::Error;
    }
    const uint32_t sec = rd32(h, swapped_);
    const uint32_t frac = rd32(h + 4, swapped_);
    const uint32_t incl = rd32(h + 8, swapped_);
    if (incl > kMaxRecordBytes) {
      fail("implausible record length " + std::to_string(incl), record_offset);
      return ReadStatus::Error;
    }
    if (frac >= (nanosecond_ ? 1'000'000'000u : 1'000'000u)) {
      fail("record timestamp fraction out of range", record_offset);
      return ReadStatus::Error;
    }
    record_.resize(incl);
    if (readBytes(record_.data(), incl) < incl) {
      fail("truncated record data (record of " + std::to_string(incl) + " bytes)", record_offset);
      return ReadStatus::Error;
    }
    ++stats_.records;
    out.t_ns = static_cast<int64_t>(sec) * 1'000'000'000 + static_cast<int64_t>(frac) * (nanosecond_ ? 1 : 1000);
    if (parseFrame(record_, out)) {
      ++stats_.datagrams;
      return ReadStatus::Datagram;
    }
  }
}

bool PcapReader::parseFrame(std::span<const uint8_t> f, UdpDatagram& out) {
  size_t ip = 0;
  uint16_t ethertype = 0;
  switch (link_type_) {
    case kLinkEthernet: {
      if (f.size() < kEthernetBytes) return ++stats_.skipped_malformed, false;
      ethertype = be16(&f[12]);
      ip = kEthernetBytes;
      for (int tags = 0; tags < 2 && (ethertype == 0x8100 || ethertype == 0x88A8); ++tags) {
        if (f.size() < ip + 4) return ++stats_.skipped_malformed, false;
        ethertype = be16(&f[ip + 2]);
        ip += 4;
      }
      break;
    }
    case kLinkSll:
      if (f.size() < 16) return ++stats_.skipped_malformed, false;
      ethertype = be16(&f[14]);
      ip = 16;
      break;
    case kLinkSll2:
      if (f.size() < 20) return ++stats_.skipped_malformed, false;
      ethertype = be16(&f[0]);
      ip = 20;
      break;
    default:  // raw IP
      ethertype = 0x0800;
      break;
  }
  if (ethertype != 0x0800) return ++stats_.skipped_non_udp, false;
  if (f.size() < ip + kIpBytes || (f[ip] >> 4) != 4) return ++stats_.skipped_non_udp, false;
  const size_t ihl = static_cast<size_t>(f[ip] & 0x0F) * 4;
  const size_t ip_total = be16(&f[ip + 2]);
  if (ihl < kIpBytes || ip_total < ihl || f.size() < ip + ihl) return ++stats_.skipped_malformed, false;
  if (f[ip + 9] != 17) return ++stats_.skipped_non_udp, false;
  const uint16_t frag = be16(&f[ip + 6]);
  if ((frag & 0x3FFF) != 0) return ++stats_.skipped_fragments, false;  // MF flag or an offset
  const size_t udp = ip + ihl;
  // Snap-truncated frames keep their datagram header; clip to what was captured.
  const size_t ip_end = ip + ip_total < f.size() ? ip + ip_total : f.size();
  if (ip_end < udp + kUdpBytes) return ++stats_.skipped_malformed, false;
  const size_t udp_len = be16(&f[udp + 4]);
  if (udp_len < kUdpBytes) return ++stats_.skipped_malformed, false;
  const size_t payload_end = udp + udp_len < ip_end ? udp + udp_len : ip_end;
  out.src_ip = be32(&f[ip + 12]);
  out.dst_ip = be32(&f[ip + 16]);
  out.src_port = be16(&f[udp]);
  out.dst_port = be16(&f[udp + 2]);
  out.payload = f.subspan(udp + kUdpBytes, payload_end - udp - kUdpBytes);
  return true;
}

// ---------------------------------------------------------------------------------------------------- writer

PcapWriter::~PcapWriter() {
  close();
}

bool PcapWriter::open(const std::string& path, size_t flush_bytes) {
  close();
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    error_ = "cannot create " + path + ": " + std::strerror(errno);
    return false;
  }
  flush_bytes_ = flush_bytes;
  datagrams_ = 0;
  uint8_t h[24] = {};
  putLe32(h, kMagicNs);
  putLe16(h + 4, 2);
  putLe16(h + 6, 4);
  putLe32(h + 16, 65535);
  putLe32(h + 20, kLinkEthernet);
  pending_.assign(h, h + sizeof h);
  return flush();
}

bool PcapWriter::write(int64_t t_ns, Endpoint src, Endpoint dst, std::span<const uint8_t> payload) {
  if (fd_ < 0) {
    error_ = "writer is not open";
    return false;
  }
  if (payload.size() > 65535 - kIpBytes - kUdpBytes || t_ns < 0) {
    error_ = "datagram too large or negative time";
    return false;
  }
  const size_t frame = kEthernetBytes + kIpBytes + kUdpBytes + payload.size();
  const size_t start = pending_.size();
  pending_.resize(start + 16 + frame);
  uint8_t* r = pending_.data() + start;
  putLe32(r, static_cast<uint32_t>(t_ns / 1'000'000'000));
  putLe32(r + 4, static_cast<uint32_t>(t_ns % 1'000'000'000));
  putLe32(r + 8, static_cast<uint32_t>(frame));
  putLe32(r + 12, static_cast<uint32_t>(frame));
  uint8_t* e = r + 16;
  std::memset(e, 0xFF, 6);  // broadcast destination, as LiDARs commonly send
  const uint8_t src_mac[6] = {0x02, 0x00, 0x00, 0x00, 0x00, 0x01};  // locally administered
  std::memcpy(e + 6, src_mac, 6);
  putBe16(e + 12, 0x0800);
  uint8_t* ip = e + kEthernetBytes;
  ip[0] = 0x45;
  ip[1] = 0;
  putBe16(ip + 2, static_cast<uint16_t>(kIpBytes + kUdpBytes + payload.size()));
  putBe16(ip + 4, ip_id_++);
  putBe16(ip + 6, 0x4000);  // don't fragment
  ip[8] = 64;
  ip[9] = 17;
  putBe16(ip + 10, 0);
  putBe32(ip + 12, src.ip);
  putBe32(ip + 16, dst.ip);
  putBe16(ip + 10, internetChecksum({ip, kIpBytes}));
  uint8_t* udp = ip + kIpBytes;
  putBe16(udp, src.port);
  putBe16(udp + 2, dst.port);
  putBe16(udp + 4, static_cast<uint16_t>(kUdpBytes + payload.size()));
  putBe16(udp + 6, 0);  // no UDP checksum (allowed over IPv4)
  if (!payload.empty()) std::memcpy(udp + kUdpBytes, payload.data(), payload.size());
  ++datagrams_;
  return pending_.size() >= flush_bytes_ ? flush() : true;
}

bool PcapWriter::flush() {
  if (fd_ < 0) return false;
  size_t done = 0;
  while (done < pending_.size()) {
    const ssize_t n = ::write(fd_, pending_.data() + done, pending_.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error_ = std::string("write failed: ") + std::strerror(errno);
      pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(done));
      return false;
    }
    done += static_cast<size_t>(n);
  }
  pending_.clear();
  return true;
}

void PcapWriter::close() {
  if (fd_ < 0) return;
  flush();
  ::close(fd_);
  fd_ = -1;
}

}  // namespace liwo::pcap
