#pragma once
// liwod's config reading (internal): Reader walks one YAML tree, filling the structs and collecting every error
// with its dotted key, so one run of --check-config reports all problems, not just the first. The sections are
// read in config_sensors.cpp (sensors, extrinsics, noise), config_runtime.cpp (dds, threads, logging),
// config_estimator.cpp (estimator) and config.cpp (the top level, cross-checks, parse/load).
#include <arpa/inet.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <liwo/daemon/config.hpp>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "config_estimator.hpp"

namespace liwo::daemon::config_detail {

inline size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

inline std::string joinNames(const std::vector<std::string_view>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + std::string(n);
  return out;
}

inline std::string fmtNum(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Walks one YAML tree; every read reports problems under its full dotted key.
class Reader {
 public:
  Reader(std::vector<ConfigError>& errors, std::filesystem::path base_dir)
      : errors_(errors), base_dir_(std::move(base_dir)) {}

  void error(const std::string& key, std::string problem) { errors_.push_back({key, std::move(problem)}); }
  void readEstimator(const YAML::Node& root, Config& c) { readEstimatorSection(root, c, errors_); }

  static std::string join(const std::string& parent, std::string_view name) {
    return parent.empty() ? std::string(name) : parent + "." + std::string(name);
  }

  // A map whose keys must all be in `allowed`; duplicates and unknown keys are errors (with a hint).
  bool checkMap(const YAML::Node& node, const std::string& key, const std::vector<std::string_view>& allowed) {
    if (!node.IsDefined() || !node.IsMap()) {
      error(key, "must be a mapping of keys to values");
      return false;
    }
    std::set<std::string> seen;
    for (const auto& kv : node) {
      if (!kv.first.IsScalar()) {
        error(key, "keys must be plain names");
        continue;
      }
      const std::string name = kv.first.Scalar();
      if (!seen.insert(name).second) error(join(key, name), "duplicate key");
      if (std::find(allowed.begin(), allowed.end(), name) != allowed.end()) continue;
      std::string_view best;
      size_t best_d = 3;
      for (const auto& a : allowed) {
        const bool prefix =
            name.size() >= 3 && (a.substr(0, name.size()) == name || name.substr(0, a.size()) == a);
        const size_t d = prefix ? 1 : editDistance(name, a);
        if (d < best_d) best_d = d, best = a;
      }
      error(join(key, name), best.empty() ? "unknown key (allowed here: " + joinNames(allowed) + ")"
                                          : "unknown key (did you mean '" + std::string(best) + "'?)");
    }
    return true;
  }

  // Child node; an absent required key is an error.
  YAML::Node child(const YAML::Node& map, const std::string& key, std::string_view name, bool required) {
    if (!map.IsDefined() || !map.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    YAML::Node c = map[std::string(name)];
    if (!c.IsDefined() && required) error(join(key, name), "missing (required)");
    return c;
  }

  bool readInt(const YAML::Node& map, const std::string& key, std::string_view name, long long lo, long long hi,
               long long& out, bool required = false) {
    const YAML::Node n = child(map, key, name, required);
    if (!n.IsDefined()) return false;
    long long v = 0;
    if (!n.IsScalar() || !YAML::convert<long long>::decode(n, v)) {
      error(join(key, name), "must be an integer, got '" + describe(n) + "'");
      return false;
    }
    if (v < lo || v > hi) {
      error(join(key, name),
            "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(v));
      return false;
    }
    out = v;
    return true;
  }

  template <class T>
  void readIntAs(const YAML::Node& map, const std::string& key, std::string_view name, long long lo, long long hi,
                 T& out, bool required = false) {
    long long v = 0;
    if (readInt(map, key, name, lo, hi, v, required)) out = static_cast<T>(v);
  }

  bool readDouble(const YAML::Node& map, const std::string& key, std::string_view name, double lo, double hi,
                  double& out, bool required = false, bool lo_open = false) {
    const YAML::Node n = child(map, key, name, required);
    if (!n.IsDefined()) return false;
    return decodeDouble(n, join(key, name), lo, hi, out, lo_open);
  }

  bool decodeDouble(const YAML::Node& n, const std::string& full_key, double lo, double hi, double& out,
                    bool lo_open = false) {
    double v = 0.0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v)) {
      error(full_key, "must be a finite number, got '" + describe(n) + "'");
      return false;
    }
    if (v < lo || v > hi || (lo_open && v == lo)) {
      error(full_key, std::string("must be in ") + (lo_open ? "(" : "[") + fmtNum(lo) + ", " + fmtNum(hi) +
                          "], got " + fmtNum(v));
      return false;
    }
    out = v;
    return true;
  }

  bool readString(const YAML::Node& map, const std::string& key, std::string_view name, std::string& out,
                  bool required = false, bool allow_empty = false) {
    const YAML::Node n = child(map, key, name, required);
    if (!n.IsDefined()) return false;
    if (!n.IsScalar()) {
      error(join(key, name), "must be a string");
      return false;
    }
    if (n.Scalar().empty() && !allow_empty) {
      error(join(key, name), "must not be empty");
      return false;
    }
    out = n.Scalar();
    return true;
  }

  void readBool(const YAML::Node& map, const std::string& key, std::string_view name, bool& out) {
    const YAML::Node n = child(map, key, name, false);
    if (!n.IsDefined()) return;
    bool v = false;
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) {
      error(join(key, name), "must be true or false, got '" + describe(n) + "'");
      return;
    }
    out = v;
  }

  template <class E>
  void readEnum(const YAML::Node& map, const std::string& key, std::string_view name,
                const std::vector<std::pair<std::string_view, E>>& choices, E& out, bool required = false) {
    std::string s;
    if (!readString(map, key, name, s, required)) return;
    for (const auto& [text, value] : choices) {
      if (s == text) {
        out = value;
        return;
      }
    }
    std::vector<std::string_view> names;
    for (const auto& c : choices) names.push_back(c.first);
    error(join(key, name), "must be one of " + joinNames(names) + ", got '" + s + "'");
  }

  void readIpv4(const YAML::Node& map, const std::string& key, std::string_view name, std::string& out) {
    std::string s;
    if (!readString(map, key, name, s)) return;
    in_addr addr{};
    if (inet_pton(AF_INET, s.c_str(), &addr) != 1) {
      error(join(key, name), "must be an IPv4 address like 192.168.1.201, got '" + s + "'");
      return;
    }
    out = s;
  }

  // A path resolved against the config file's folder.
  bool readPath(const YAML::Node& map, const std::string& key, std::string_view name, std::filesystem::path& out,
                bool required) {
    std::string s;
    if (!readString(map, key, name, s, required)) return false;
    const std::filesystem::path p(s);
    out = p.is_absolute() ? p : base_dir_ / p;
    return true;
  }

  // A fixed-length list of finite numbers.
  bool readVector(const YAML::Node& n, const std::string& full_key, size_t len, double lo, double hi,
                  std::vector<double>& out) {
    if (!n.IsDefined() || !n.IsSequence() || n.size() != len) {
      error(full_key, "must be a list of " + std::to_string(len) + " numbers");
      return false;
    }
    out.assign(len, 0.0);
    bool ok = true;
    for (size_t i = 0; i < len; ++i)
      ok = decodeDouble(n[i], full_key + "[" + std::to_string(i) + "]", lo, hi, out[i]) && ok;
    return ok;
  }

  static std::string describe(const YAML::Node& n) {
    if (!n.IsDefined()) return "nothing";
    if (n.IsScalar()) return n.Scalar().substr(0, 40);
    if (n.IsSequence()) return "a list";
    if (n.IsMap()) return "a mapping";
    return "null";
  }

 private:
  std::vector<ConfigError>& errors_;
  std::filesystem::path base_dir_;
};

// Sections, each under its dotted key (e.g. "sensors.lidar"); problems go to the reader.
void readLidar(Reader& r, const YAML::Node& n, const std::string& key, LidarConfig& c);
void readImu(Reader& r, const YAML::Node& n, const std::string& key, ImuConfig& c);
void readCan(Reader& r, const YAML::Node& n, const std::string& key, CanConfig& c);
void readTransform(Reader& r, const YAML::Node& n, const std::string& key, Eigen::Isometry3d& T);
void readNoise(Reader& r, const YAML::Node& n, const std::string& key, NoiseConfig& c);
void readDds(Reader& r, const YAML::Node& n, const std::string& key, DdsConfig& c);
void readThreads(Reader& r, const YAML::Node& n, const std::string& key, ThreadsConfig& c);
void readLogging(Reader& r, const YAML::Node& n, const std::string& key, LoggingConfig& c);

}  // namespace liwo::daemon::config_detail
