// liwo-dump: inspect captures with the same decoders liwod uses.
//   liwo-dump --pcap FILE --sweeps-csv DIR      one CSV per assembled sweep: x,y,z,intensity,ring,t_ns
//   liwo-dump --can LOG --dbc FILE --signals NAME[,NAME...] --csv OUT      t_s + one column per signal
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/dbc.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/sweep_assembler.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"

namespace {

using namespace liwo;

// The model named on the command line, or the one the first data packet's factory byte names.
std::optional<velodyne::Model> detectModel(const std::string& pcap_path, uint16_t port) {
  pcap::PcapReader reader;
  if (!reader.open(pcap_path)) return std::nullopt;
  pcap::UdpDatagram d;
  while (reader.next(d) == pcap::ReadStatus::Datagram) {
    if (d.dst_port == port && d.payload.size() == velodyne::kPacketBytes)
      return velodyne::modelFromProductId(d.payload[velodyne::kPacketBytes - 1]);
  }
  return std::nullopt;
}

void writeSweepCsv(const std::filesystem::path& path, const Sweep& sweep) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) throw std::runtime_error("cannot write " + path.string());
  std::fputs("x,y,z,intensity,ring,t_ns\n", f);
  for (const Point& p : sweep.points)
    std::fprintf(f, "%.4f,%.4f,%.4f,%.0f,%u,%lld\n", p.x, p.y, p.z, p.intensity, static_cast<unsigned>(p.ring),
                 static_cast<long long>(p.t_ns));
  if (std::fclose(f) != 0) throw std::runtime_error("error writing " + path.string());
}

int dumpPcap(const std::string& pcap_path, const std::string& out_dir, std::string model_name, uint16_t port,
             double cut_deg, bool skip_partial) {
  std::optional<velodyne::Model> model;
  if (!model_name.empty()) {
    model = velodyne::modelFromName(model_name);
    if (!model) throw std::runtime_error("unknown --model '" + model_name + "' (VLP16, VLP32C, HDL32E)");
  } else {
    model = detectModel(pcap_path, port);
    if (!model)
      throw std::runtime_error(
          fmt::format("{}: no Velodyne data packet (1206 bytes, port {}) with a known "
                      "product id; give --model",
                      pcap_path, port));
  }
  std::filesystem::create_directories(out_dir);
  velodyne::DecoderConfig dc;
  dc.model = *model;
  velodyne::PacketDecoder decoder(dc);
  velodyne::SweepAssemblerConfig sc;
  sc.cut_azimuth_deg = cut_deg;
  velodyne::SweepAssembler assembler(*model, sc);

  pcap::PcapReader reader;
  if (!reader.open(pcap_path)) throw std::runtime_error(reader.error());
  int written = 0;
  size_t points = 0;
  auto drain = [&] {
    while (velodyne::SweepHandle h = assembler.pop()) {
      if (!(skip_partial && h.partial)) {
        writeSweepCsv(std::filesystem::path(out_dir) / fmt::format("sweep_{:06d}.csv", written), *h.sweep);
        points += h.sweep->points.size();
        ++written;
      }
      assembler.release(h);
    }
  };
  pcap::UdpDatagram d;
  pcap::ReadStatus st;
  while ((st = reader.next(d)) == pcap::ReadStatus::Datagram) {
    if (d.dst_port != port) continue;
    assembler.addPacket(decoder, d.payload, d.t_ns);
    drain();
  }
  assembler.flush();
  drain();
  const auto& ds = decoder.stats();
  const auto& ss = assembler.stats();
  std::fprintf(stderr,
               "liwo-dump: %s %s: %llu packets (%llu bad size, %llu wrong model, %llu bad block), %d sweeps "
               "written (%llu complete, %llu partial), %zu points\n",
               pcap_path.c_str(), std::string(velodyne::modelName(*model)).c_str(),
               static_cast<unsigned long long>(ds.packets), static_cast<unsigned long long>(ds.bad_size),
               static_cast<unsigned long long>(ds.wrong_model), static_cast<unsigned long long>(ds.bad_block),
               written, static_cast<unsigned long long>(ss.complete), static_cast<unsigned long long>(ss.partial),
               points);
  if (st == pcap::ReadStatus::Error) {
    std::fprintf(stderr, "liwo-dump: %s\n", reader.error().c_str());
    return 1;
  }
  return 0;
}

struct WantedSignal {
  const DbcMessage* message;
  const DbcSignal* signal;
};

// NAME or MESSAGE.NAME; a bare name must be unique in the DBC.
WantedSignal findSignal(const DbcDatabase& db, const std::string& spec) {
  const auto dot = spec.find('.');
  if (dot != std::string::npos) {
    const DbcMessage* m = db.message(std::string_view(spec).substr(0, dot));
    if (m == nullptr) throw std::runtime_error("no message '" + spec.substr(0, dot) + "' in the DBC");
    const DbcSignal* s = m->signal(std::string_view(spec).substr(dot + 1));
    if (s == nullptr)
      throw std::runtime_error("message " + m->name + " has no signal '" + spec.substr(dot + 1) + "'");
    return {m, s};
  }
  std::vector<WantedSignal> hits;
  for (const DbcMessage& m : db.messages)
    if (const DbcSignal* s = m.signal(spec)) hits.push_back({&m, s});
  if (hits.empty()) throw std::runtime_error("no signal '" + spec + "' in the DBC");
  if (hits.size() > 1) {
    std::string names;
    for (const auto& h : hits) names += " " + h.message->name + "." + spec;
    throw std::runtime_error("signal '" + spec + "' is ambiguous; name one of:" + names);
  }
  return hits.front();
}

int dumpCan(const std::string& log_path, const std::string& dbc_path, const std::vector<std::string>& specs,
            const std::string& csv_path, const std::string& iface) {
  const DbcDatabase db = loadDbc(dbc_path);
  std::vector<WantedSignal> wanted;
  for (const auto& s : specs) wanted.push_back(findSignal(db, s));
  std::ifstream in(log_path);
  if (!in) throw std::runtime_error("cannot open " + log_path);
  std::ofstream out(csv_path);
  if (!out) throw std::runtime_error("cannot write " + csv_path);
  out << "t_s";
  // Header: the names as given; values in each signal's DBC unit (listed on stderr).
  for (const auto& s : specs) out << ',' << s;
  out << '\n';
  for (const auto& w : wanted)
    std::fprintf(stderr, "liwo-dump: %s.%s in %s\n", w.message->name.c_str(), w.signal->name.c_str(),
                 w.signal->unit.empty() ? "(no unit)" : w.signal->unit.c_str());

  CandumpReader reader(in);
  CandumpRecord rec;
  size_t rows = 0;
  while (reader.next(rec)) {
    if (!iface.empty() && rec.iface != iface) continue;
    const CanFrame& f = rec.frame;
    bool any = false;
    std::string line = fmt::format("{}.{:06d}", f.t_ns / 1'000'000'000, (f.t_ns % 1'000'000'000) / 1000);
    for (const auto& w : wanted) {
      line += ',';
      if (f.id != w.message->id || f.extended != w.message->extended || f.error || f.rtr) continue;
      if (const std::optional<double> v = dbcDecode(*w.message, *w.signal, f)) {
        line += fmt::format("{:.10g}", *v);
        any = true;
      }
    }
    if (any) {
      out << line << '\n';
      ++rows;
    }
  }
  out.close();
  if (!out) throw std::runtime_error("error writing " + csv_path);
  std::fprintf(stderr, "liwo-dump: %s: %lld frames, %zu rows written to %s, %lld bad lines\n", log_path.c_str(),
               static_cast<long long>(reader.frameCount()), rows, csv_path.c_str(),
               static_cast<long long>(reader.errorCount()));
  for (const auto& e : reader.errors())
    std::fprintf(stderr, "  %s:%lld: %s\n", log_path.c_str(), static_cast<long long>(e.line), e.message.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"liwo-dump: decode Velodyne pcap captures into sweeps, or CAN logs into DBC signals"};
  std::string pcap_path, sweeps_dir, model, can_log, dbc, csv, iface;
  std::vector<std::string> signals;
  uint16_t port = 2368;
  double cut_deg = 0.0;
  bool skip_partial = false;
  auto* o_pcap =
      app.add_option("--pcap", pcap_path, "pcap capture with Velodyne data packets")->check(CLI::ExistingFile);
  auto* o_sweeps = app.add_option("--sweeps-csv", sweeps_dir, "folder for one CSV per assembled sweep");
  app.add_option("--model", model, "VLP16, VLP32C or HDL32E (default: from the packets' factory bytes)");
  app.add_option("--port", port, "UDP destination port of the data packets")->capture_default_str();
  app.add_option("--cut-azimuth", cut_deg, "azimuth (deg, Velodyne clockwise) where sweeps are cut")
      ->capture_default_str();
  app.add_flag("--skip-partial", skip_partial, "do not write sweeps cut short (start/end of capture, gaps)");
  auto* o_can = app.add_option("--can", can_log, "candump log file")->check(CLI::ExistingFile);
  auto* o_dbc = app.add_option("--dbc", dbc, "DBC file")->check(CLI::ExistingFile);
  auto* o_sig = app.add_option("--signals", signals, "signal names (NAME or MESSAGE.NAME)")->delimiter(',');
  auto* o_csv = app.add_option("--csv", csv, "CSV output: t_s plus one column per signal");
  app.add_option("--iface", iface, "only frames of this CAN interface (default: all)");
  o_pcap->needs(o_sweeps);
  o_sweeps->needs(o_pcap);
  o_can->needs(o_dbc)->needs(o_sig)->needs(o_csv);
  o_pcap->excludes(o_can);
  CLI11_PARSE(app, argc, argv);
  try {
    if (!pcap_path.empty()) return dumpPcap(pcap_path, sweeps_dir, model, port, cut_deg, skip_partial);
    if (!can_log.empty()) return dumpCan(can_log, dbc, signals, csv, iface);
    std::fprintf(
        stderr, "liwo-dump: give --pcap FILE --sweeps-csv DIR, or --can LOG --dbc FILE --signals ... --csv OUT\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "liwo-dump: error: %s\n", e.what());
    return 1;
  }
}
