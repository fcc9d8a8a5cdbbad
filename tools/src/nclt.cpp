#include "liwo/tools/nclt.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cstring>

#include "liwo/tools/line_parser.hpp"

namespace liwo::nclt {

namespace {

using text::Line;
using text::ParseError;

constexpr uint16_t kMagic = 0xAD9C;

int64_t utimeField(const std::string& name, const Line& line) {
  int64_t v = 0;
  if (line.fields.empty() || !text::parseInt64(line.fields[0], v) || v < 0 || v > INT64_MAX / 1000)
    throw ParseError(name, line.number,
                     fmt::format("column 1: not a utime (integer microseconds): '{}'",
                                 line.fields.empty() ? "" : std::string(line.fields[0].substr(0, 40))));
  return v;
}

void requireFields(const std::string& name, const Line& line, std::size_t n, std::string_view what) {
  if (line.fields.size() != n)
    throw ParseError(name, line.number,
                     fmt::format("expected {} fields ({}), got {}", n, what, line.fields.size()));
}

void requireNotBefore(const std::string& name, const Line& line, int64_t t, int64_t prev, bool have_prev) {
  if (have_prev && t < prev)
    throw ParseError(name, line.number, fmt::format("utime {} is before the previous utime {}", t, prev));
}

bool isNanToken(std::string_view s) {
  if (!s.empty() && (s.front() == '-' || s.front() == '+')) s.remove_prefix(1);
  if (s.size() != 3) return false;
  return std::tolower(static_cast<unsigned char>(s[0])) == 'n' &&
         std::tolower(static_cast<unsigned char>(s[1])) == 'a' &&
         std::tolower(static_cast<unsigned char>(s[2])) == 'n';
}

uint16_t le16(const char* p) {
  return static_cast<uint16_t>(static_cast<unsigned char>(p[0]) | static_cast<unsigned char>(p[1]) << 8);
}
uint32_t le32(const char* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}
uint64_t le64(const char* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

float toMetres(uint16_t raw) {
  return static_cast<float>(0.005 * raw - 100.0);
}

Point hitToPoint(const char* h, int64_t t_ns) {
  Point p;
  p.x = toMetres(le16(h));
  p.y = toMetres(le16(h + 2));
  p.z = toMetres(le16(h + 4));
  p.intensity = static_cast<float>(static_cast<unsigned char>(h[6]));
  p.ring = static_cast<unsigned char>(h[7]);
  p.t_ns = t_ns;
  return p;
}

// Validates a packet header; returns num_hits.
uint32_t checkHeader(const char* h, const std::string& name, uint64_t offset, int64_t& utime_us) {
  for (int k = 0; k < 4; ++k)
    if (le16(h + 2 * k) != kMagic)
      throw ParseError(name, 0, fmt::format("byte {}: bad packet magic (expected 4 x 0xad9c)", offset));
  const uint32_t n = le32(h + 8);
  if (n > kMaxHitsPerPacket)
    throw ParseError(name, 0, fmt::format("byte {}: packet claims {} hits (corrupt header)", offset, n));
  const uint64_t utime = le64(h + 12);
  if (utime > static_cast<uint64_t>(INT64_MAX / 1000))
    throw ParseError(name, 0, fmt::format("byte {}: utime {} out of range", offset, utime));
  utime_us = static_cast<int64_t>(utime);
  return n;
}

void hitsToPoints(const char* data, uint32_t n, int64_t t_ns, std::vector<Point>& out) {
  out.clear();
  out.reserve(n);
  for (uint32_t i = 0; i < n; ++i) out.push_back(hitToPoint(data + static_cast<std::size_t>(i) * kHitBytes, t_ns));
}

}  // namespace

std::vector<Ms25Sample> parseMs25(std::string_view text, const std::string& name) {
  std::vector<Ms25Sample> out;
  text::forEachDataLine(text, [&](const Line& line) {
    requireFields(name, line, 10, "utime, mag xyz, accel xyz, rot rate xyz");
    Ms25Sample s;
    s.utime_us = utimeField(name, line);
    requireNotBefore(name, line, s.utime_us, out.empty() ? 0 : out.back().utime_us, !out.empty());
    double v[9];
    text::parseDoubles(name, line, 1, 9, v);
    s.mag_gauss = Eigen::Vector3d(v[0], v[1], v[2]);
    s.acc_mps2 = Eigen::Vector3d(v[3], v[4], v[5]);
    s.gyro_radps = Eigen::Vector3d(v[6], v[7], v[8]);
    out.push_back(s);
  });
  return out;
}

std::vector<Ms25Sample> readMs25(const std::filesystem::path& path) {
  return parseMs25(text::readFile(path), path.string());
}

std::vector<ImuSample> toImuSamples(const std::vector<Ms25Sample>& ms) {
  std::vector<ImuSample> out;
  out.reserve(ms.size());
  for (const auto& m : ms) {
    ImuSample s;
    s.t_ns = m.utime_us * 1000;
    s.gyro_radps = m.gyro_radps;
    s.acc_mps2 = m.acc_mps2;
    out.push_back(s);
  }
  return out;
}

std::vector<WheelSample> parseWheels(std::string_view text, const std::string& name) {
  std::vector<WheelSample> out;
  int64_t prev = 0;
  text::forEachDataLine(text, [&](const Line& line) {
    requireFields(name, line, 3, "utime, left m/s, right m/s");
    const int64_t utime = utimeField(name, line);
    requireNotBefore(name, line, utime, prev, !out.empty());
    prev = utime;
    double v[2];
    text::parseDoubles(name, line, 1, 2, v);
    WheelSample w;
    w.t_ns = utime * 1000;
    w.left_mps = v[0];
    w.right_mps = v[1];
    out.push_back(w);
  });
  return out;
}

std::vector<WheelSample> readWheels(const std::filesystem::path& path) {
  return parseWheels(text::readFile(path), path.string());
}

Eigen::Quaterniond GroundTruthPose::rotation() const {
  return Eigen::Quaterniond(Eigen::AngleAxisd(rph_rad.z(), Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(rph_rad.y(), Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(rph_rad.x(), Eigen::Vector3d::UnitX()))
      .normalized();
}

GroundTruth parseGroundTruth(std::string_view text, const std::string& name) {
  GroundTruth gt;
  text::forEachDataLine(text, [&](const Line& line) {
    requireFields(name, line, 7, "utime, x, y, z, roll, pitch, heading");
    GroundTruthPose p;
    p.utime_us = utimeField(name, line);
    if (std::any_of(line.fields.begin() + 1, line.fields.end(), isNanToken)) {
      ++gt.skipped_nan_rows;
      return;
    }
    if (!gt.poses.empty() && p.utime_us <= gt.poses.back().utime_us)
      throw ParseError(
          name, line.number,
          fmt::format("utime {} does not increase (previous {})", p.utime_us, gt.poses.back().utime_us));
    double v[6];
    text::parseDoubles(name, line, 1, 6, v);
    p.xyz_m = Eigen::Vector3d(v[0], v[1], v[2]);
    p.rph_rad = Eigen::Vector3d(v[3], v[4], v[5]);
    gt.poses.push_back(p);
  });
  return gt;
}

GroundTruth readGroundTruth(const std::filesystem::path& path) {
  return parseGroundTruth(text::readFile(path), path.string());
}

eval::Trajectory toTrajectory(const GroundTruth& gt) {
  eval::Trajectory t;
  t.reserve(gt.poses.size());
  for (const auto& p : gt.poses) {
    eval::StampedPose s;
    s.t_s = static_cast<double>(p.utime_us) * 1e-6;
    s.p = p.xyz_m;
    s.q = p.rotation();
    t.push_back(s);
  }
  return t;
}

std::vector<VelodynePacket> parseVelodyneHits(std::string_view bytes, const std::string& name) {
  std::vector<VelodynePacket> out;
  std::size_t at = 0;
  while (at < bytes.size()) {
    if (bytes.size() - at < kPacketHeaderBytes)
      throw ParseError(name, 0, fmt::format("byte {}: truncated packet header", at));
    VelodynePacket pkt;
    pkt.byte_offset = at;
    const uint32_t n = checkHeader(bytes.data() + at, name, at, pkt.utime_us);
    const std::size_t body = static_cast<std::size_t>(n) * kHitBytes;
    if (bytes.size() - at - kPacketHeaderBytes < body)
      throw ParseError(name, 0, fmt::format("byte {}: packet of {} hits is truncated", at, n));
    hitsToPoints(bytes.data() + at + kPacketHeaderBytes, n, pkt.utime_us * 1000, pkt.points);
    out.push_back(std::move(pkt));
    at += kPacketHeaderBytes + body;
  }
  return out;
}

VelodyneHitsReader::VelodyneHitsReader(const std::filesystem::path& path)
    : name_(path.string()), in_(path, std::ios::binary) {
  if (!in_) throw ParseError(name_, 0, "cannot open file");
}

bool VelodyneHitsReader::next(VelodynePacket& packet) {
  char header[kPacketHeaderBytes];
  in_.read(header, sizeof header);
  const auto got = static_cast<std::size_t>(in_.gcount());
  if (got == 0) return false;
  if (got < sizeof header) throw ParseError(name_, 0, fmt::format("byte {}: truncated packet header", offset_));
  packet.byte_offset = offset_;
  const uint32_t n = checkHeader(header, name_, offset_, packet.utime_us);
  std::string body(static_cast<std::size_t>(n) * kHitBytes, '\0');
  in_.read(body.data(), static_cast<std::streamsize>(body.size()));
  if (static_cast<std::size_t>(in_.gcount()) != body.size())
    throw ParseError(name_, 0, fmt::format("byte {}: packet of {} hits is truncated", offset_, n));
  hitsToPoints(body.data(), n, packet.utime_us * 1000, packet.points);
  offset_ += kPacketHeaderBytes + body.size();
  return true;
}

Sweep parseVelodyneSync(std::string_view bytes, const std::string& name, int64_t utime_us) {
  if (bytes.size() % kHitBytes != 0)
    throw ParseError(
        name, 0,
        fmt::format("size {} is not a multiple of 8 bytes (x y z uint16, intensity, laser)", bytes.size()));
  if (utime_us < 0 || utime_us > INT64_MAX / 1000) throw ParseError(name, 0, "utime out of range");
  Sweep s;
  s.t_end_ns = utime_us * 1000;
  s.t_begin_ns = s.t_end_ns - 100'000'000;
  hitsToPoints(bytes.data(), static_cast<uint32_t>(bytes.size() / kHitBytes), s.t_end_ns, s.points);
  return s;
}

Sweep readVelodyneSync(const std::filesystem::path& path) {
  int64_t utime = 0;
  if (!text::parseInt64(path.stem().string(), utime))
    throw ParseError(path.string(), 0, "file name is not <utime>.bin");
  return parseVelodyneSync(text::readFile(path), path.string(), utime);
}

}  // namespace liwo::nclt
