#include "liwo/tools/latency_report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "liwo/tools/line_parser.hpp"
#include "liwo/tools/plot.hpp"

namespace liwo::latency {

namespace {

constexpr std::size_t kFields = 14;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

constexpr std::string_view kStampColumns[kStampCount] = {
    "first_packet_ns", "last_packet_ns", "assembled_ns",   "dequeued_ns",  "inputs_ready_ns",
    "preprocessed_ns", "optimised_ns",   "map_updated_ns", "published_ns",
};

std::string_view stageName(int stamp) {
  std::string_view s = kStampColumns[stamp];
  return s.substr(0, s.size() - 3);  // without "_ns"
}

std::string_view stripCr(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

// Comma-separated fields, nothing trimmed: the CSV is machine-written, so a blank is an error, not padding.
std::vector<std::string_view> splitCommas(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      out.push_back(line.substr(start));
      return out;
    }
    out.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
}

bool knownOutcome(std::string_view o) {
  if (o == "published" || o == "late_inputs" || o == "deadline_miss" || o == "ended_by_silence") return true;
  constexpr std::string_view kRejected = "rejected:";
  return o.size() > kRejected.size() && o.substr(0, kRejected.size()) == kRejected;
}

int64_t nonNegative(const std::string& file, std::size_t line, std::string_view column, std::string_view token) {
  int64_t v = 0;
  if (!text::parseInt64(token, v) || v < 0)
    throw text::ParseError(file, line,
                           fmt::format("column '{}': expected a non-negative integer, got '{}'", column, token));
  return v;
}

double ms(int64_t ns) {
  return static_cast<double>(ns) / 1e6;
}

std::string msText(double v) {
  return std::isnan(v) ? "n/a" : fmt::format("{:.3f}", v);
}

// The percentiles as JSON members, appended to the object o (NaN is written as null).
void percentilesJson(nlohmann::ordered_json& o, const Percentiles& p) {
  o["count"] = p.count;
  o["p50"] = p.p50;
  o["p90"] = p.p90;
  o["p99"] = p.p99;
  o["p99_9"] = p.p99_9;
  o["max"] = p.max;
}

std::string percentilesLine(std::string_view name, const Percentiles& p) {
  return fmt::format("  {:<28} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}\n", name, p.count, msText(p.p50), msText(p.p90),
                     msText(p.p99), msText(p.p99_9), msText(p.max));
}

struct E2eSample {
  double t_s = 0.0;  // since the first sweep's last packet
  double e2e_ms = 0.0;
  double cpu_ms = kNan;
};

std::vector<E2eSample> e2eSamples(const std::vector<SweepRow>& rows) {
  int64_t t0 = 0;
  for (const auto& r : rows)
    if (r.stamp_ns[kLastPacket] != 0 && (t0 == 0 || r.stamp_ns[kLastPacket] < t0)) t0 = r.stamp_ns[kLastPacket];
  std::vector<E2eSample> out;
  for (const auto& r : rows) {
    if (!r.published() || r.stamp_ns[kLastPacket] == 0) continue;
    out.push_back({ms(r.stamp_ns[kLastPacket] - t0) * 1e-3, ms(r.stamp_ns[kPublished] - r.latencyStartNs()),
                   r.cpu_ns > 0 ? ms(r.cpu_ns) : kNan});
  }
  if (out.empty()) throw std::runtime_error("no published sweep with a last-packet stamp: nothing to plot");
  return out;
}

plot::Series deadlineLine(double deadline_ms, bool vertical, double lo, double hi) {
  plot::Series s{fmt::format("deadline {:g} ms", deadline_ms), {}, {200, 30, 30}, false, 1};
  if (vertical)
    s.xy = {{deadline_ms, lo}, {deadline_ms, hi}};
  else
    s.xy = {{lo, deadline_ms}, {hi, deadline_ms}};
  return s;
}

}  // namespace

std::string_view stampColumn(int stamp) {
  if (stamp < 0 || stamp >= kStampCount) throw std::out_of_range("latency: no such stamp");
  return kStampColumns[stamp];
}

std::vector<SweepRow> parseCsv(std::string_view text, const std::string& file) {
  std::vector<SweepRow> rows;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  bool header_seen = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = stripCr(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (!header_seen) {
      if (line != kCsvHeader)
        throw text::ParseError(file, line_no,
                               fmt::format("not a liwod latency CSV: expected the header '{}'", kCsvHeader));
      header_seen = true;
      continue;
    }
    if (line.empty()) continue;  // e.g. the file's final newline
    const auto f = splitCommas(line);
    if (f.size() != kFields)
      throw text::ParseError(file, line_no, fmt::format("expected {} fields, got {}", kFields, f.size()));
    SweepRow r;
    r.line = line_no;
    r.seq = static_cast<uint64_t>(nonNegative(file, line_no, "seq", f[0]));
    r.t_end_ns = nonNegative(file, line_no, "t_end_ns", f[1]);
    r.points = nonNegative(file, line_no, "points", f[2]);
    for (int s = 0; s < kStampCount; ++s) r.stamp_ns[s] = nonNegative(file, line_no, kStampColumns[s], f[3 + s]);
    r.cpu_ns = nonNegative(file, line_no, "cpu_ns", f[12]);
    if (!knownOutcome(f[13]))
      throw text::ParseError(file, line_no,
                             fmt::format("column 'outcome': '{}' is not published, late_inputs, deadline_miss, "
                                         "ended_by_silence or rejected:<reason>",
                                         f[13]));
    r.outcome = std::string(f[13]);
    rows.push_back(std::move(r));
  }
  if (!header_seen) throw text::ParseError(file, 1, "empty file: expected the latency CSV header");
  return rows;
}

std::vector<SweepRow> readCsv(const std::filesystem::path& path) {
  return parseCsv(text::readFile(path), path.string());
}

double nearestRank(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return kNan;
  const double n = static_cast<double>(sorted.size());
  // Rank ceil(p/100 * n), 1-based; the small epsilon keeps e.g. 0.9 * 10 from rounding up to 10.000000001.
  auto rank = static_cast<std::size_t>(std::ceil(p / 100.0 * n - 1e-9));
  rank = std::clamp<std::size_t>(rank, 1, sorted.size());
  return sorted[rank - 1];
}

Percentiles percentiles(std::vector<double> values) {
  Percentiles p;
  p.count = values.size();
  std::sort(values.begin(), values.end());
  p.p50 = nearestRank(values, 50.0);
  p.p90 = nearestRank(values, 90.0);
  p.p99 = nearestRank(values, 99.0);
  p.p99_9 = nearestRank(values, 99.9);
  p.max = values.empty() ? kNan : values.back();
  return p;
}

Report analyse(const std::vector<SweepRow>& rows, double deadline_ms) {
  Report r;
  r.sweeps = rows.size();
  r.deadline_ms = deadline_ms;
  for (int s = 0; s + 1 < kStampCount; ++s) {
    StageStats st;
    st.from = s;
    st.to = s + 1;
    st.name = fmt::format("{}->{}", stageName(s), stageName(s + 1));
    std::vector<double> v;
    for (const auto& row : rows) {
      const int64_t a = row.stamp_ns[s], b = row.stamp_ns[s + 1];
      if (a == 0 || b == 0) continue;
      if (b < a) ++st.negative;
      v.push_back(ms(b - a));
    }
    st.ms = percentiles(std::move(v));
    r.stages.push_back(std::move(st));
  }
  std::vector<double> e2e, cpu;
  int64_t t_min = 0, t_max = 0;
  for (const auto& row : rows) {
    ++r.outcomes[row.outcome];
    const int64_t last = row.stamp_ns[kLastPacket];
    if (last != 0) {
      t_min = t_min == 0 ? last : std::min(t_min, last);
      t_max = std::max(t_max, last);
    }
    if (row.cpu_ns > 0) cpu.push_back(ms(row.cpu_ns));
    bool missed = row.outcome == "deadline_miss";
    if (row.published()) {
      ++r.published;
      if (last != 0) {
        const double e = ms(row.stamp_ns[kPublished] - row.latencyStartNs());
        e2e.push_back(e);
        missed = missed || e > deadline_ms;
      }
    }
    if (missed) ++r.deadline_misses;
  }
  r.e2e_ms = percentiles(std::move(e2e));
  r.cpu_ms = percentiles(std::move(cpu));
  r.duration_s = ms(t_max - t_min) * 1e-3;
  return r;
}

std::string reportText(const Report& r) {
  std::string s = fmt::format("{} sweeps over {:.1f} s, {} published; deadline {:g} ms\n", r.sweeps, r.duration_s,
                              r.published, r.deadline_ms);
  s += fmt::format("latency [ms]                   {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}\n", "count", "p50", "p90",
                   "p99", "p99.9", "max");
  for (const auto& st : r.stages) s += percentilesLine(st.name, st.ms);
  s += percentilesLine("end-to-end (published-last)", r.e2e_ms);
  s += percentilesLine("cpu per sweep", r.cpu_ms);
  for (const auto& st : r.stages)
    if (st.negative > 0)
      s += fmt::format("warning: {} sweeps have {} before {} (stamps out of order)\n", st.negative,
                       stampColumn(st.to), stampColumn(st.from));
  s +=
      fmt::format("deadline misses (> {:g} ms or reported deadline_miss): {}\n", r.deadline_ms, r.deadline_misses);
  s += "outcomes:";
  if (r.outcomes.empty()) s += " (none)";
  for (const auto& [name, n] : r.outcomes) s += fmt::format(" {}={}", name, n);
  s += "\n";
  return s;
}

std::string summaryLine(const Report& r) {
  return fmt::format("e2e_p50_ms={:.3f} e2e_p99_ms={:.3f} e2e_max_ms={:.3f} deadline_misses={} sweeps={}",
                     r.e2e_ms.p50, r.e2e_ms.p99, r.e2e_ms.max, r.deadline_misses, r.sweeps);
}

std::string reportJson(const Report& r, const std::string& csv_path) {
  using Json = nlohmann::ordered_json;  // keys in the order written (docs/latency.md)
  Json j = {{"csv", csv_path},
            {"sweeps", r.sweeps},
            {"published", r.published},
            {"duration_s", r.duration_s},
            {"deadline_ms", r.deadline_ms},
            {"deadline_misses", r.deadline_misses}};
  Json stages = Json::array();
  for (const auto& st : r.stages) {
    Json s = {{"name", st.name}, {"negative", st.negative}};
    percentilesJson(s, st.ms);
    stages.push_back(std::move(s));
  }
  j["stages_ms"] = std::move(stages);
  percentilesJson(j["end_to_end_ms"], r.e2e_ms);
  percentilesJson(j["cpu_ms"], r.cpu_ms);
  j["outcomes"] = Json::object();
  for (const auto& [name, n] : r.outcomes) j["outcomes"][name] = n;
  // Invalid UTF-8 (e.g. in the CSV path or an outcome) becomes U+FFFD instead of an exception.
  return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

void writeHistogram(const std::filesystem::path& path, const std::vector<SweepRow>& rows, double deadline_ms) {
  const auto samples = e2eSamples(rows);
  std::vector<double> v;
  for (const auto& s : samples) v.push_back(s.e2e_ms);
  const Percentiles p = percentiles(v);
  // About 50 bins of a 1/2/5 x 10^k width from 0 to the largest sample.
  const double raw = std::max(p.max, 1e-3) / 50.0;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double width = raw <= mag ? mag : raw <= 2 * mag ? 2 * mag : raw <= 5 * mag ? 5 * mag : 10 * mag;
  const auto bins = static_cast<std::size_t>(std::floor(p.max / width)) + 1;
  std::vector<std::size_t> count(bins, 0);
  for (double x : v) ++count[std::min(bins - 1, static_cast<std::size_t>(std::max(0.0, x) / width))];
  plot::Series outline{"sweeps", {}, {30, 90, 200}, false, 2};
  outline.xy.emplace_back(0.0, 0.0);
  std::size_t peak = 0;
  for (std::size_t i = 0; i < bins; ++i) {  // a step outline: up, across, down per bin
    const double c = static_cast<double>(count[i]);
    outline.xy.emplace_back(static_cast<double>(i) * width, c);
    outline.xy.emplace_back(static_cast<double>(i + 1) * width, c);
    peak = std::max(peak, count[i]);
  }
  outline.xy.emplace_back(static_cast<double>(bins) * width, 0.0);
  plot::Panel panel;
  panel.title = fmt::format("End-to-end latency, {} sweeps: p50 {:.2f} p99 {:.2f} max {:.2f} ms", p.count, p.p50,
                            p.p99, p.max);
  panel.x_label = fmt::format("published - last packet [ms] (bin {:g} ms)", width);
  panel.y_label = "sweeps";
  // Headroom above the tallest bin, so that the legend (top left, where short latencies are) hides no bar.
  const double top = 1.3 * static_cast<double>(peak);
  plot::Series headroom{"", {{0.0, top}}, {255, 255, 255}, false, 1};  // one point: extends the range only
  panel.series = {outline, headroom};
  if (deadline_ms <= 1.5 * static_cast<double>(bins) * width)
    panel.series.push_back(deadlineLine(deadline_ms, true, 0.0, top));
  else
    panel.title += fmt::format(" (deadline {:g} ms off scale)", deadline_ms);
  plot::writeFigure(path, {panel}, 1000, {500});
}

void writeTimeline(const std::filesystem::path& path, const std::vector<SweepRow>& rows, double deadline_ms) {
  const auto samples = e2eSamples(rows);
  plot::Series e2e{"end-to-end", {}, {30, 90, 200}, true, 1};
  plot::Series cpu{"cpu", {}, {220, 80, 20}, true, 1};
  double t_end = 0.0, e2e_max = 0.0;
  for (const auto& s : samples) {
    e2e.xy.emplace_back(s.t_s, s.e2e_ms);
    if (!std::isnan(s.cpu_ms)) cpu.xy.emplace_back(s.t_s, s.cpu_ms);
    t_end = std::max(t_end, s.t_s);
    e2e_max = std::max(e2e_max, s.e2e_ms);
  }
  plot::Panel top;
  top.title = fmt::format("End-to-end latency per sweep ({} published)", samples.size());
  top.x_label = "time [s]";
  top.y_label = "latency [ms]";
  top.series = {e2e};
  if (deadline_ms <= 1.5 * e2e_max) top.series.push_back(deadlineLine(deadline_ms, false, 0.0, t_end));
  if (cpu.xy.empty()) {  // no CPU stamps: the latency panel alone
    plot::writeFigure(path, {top}, 1000, {420});
    return;
  }
  plot::Panel bottom;
  bottom.title = "Estimator CPU time per sweep";
  bottom.x_label = "time [s]";
  bottom.y_label = "cpu [ms]";
  bottom.series = {cpu};
  plot::writeFigure(path, {top, bottom}, 1000, {420, 320});
}

}  // namespace liwo::latency
