// liwo-echo: print or record liwod's DDS topics.
//   liwo-echo [--domain N] --topic NAME [--type odometry|pose|status] [--count N] [--timeout S] [--tum OUT.tum]
// The type is inferred from the topic name's last part when --type is absent. Exit 0 once --count messages
// arrived (or, without --count, at the timeout or Ctrl-C after at least one); 1 when fewer arrived in time.
#include <dds/dds.h>
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <liwo/daemon/dds_topics.hpp>
#include <string>
#include <thread>

namespace {

using namespace liwo::daemon;

std::atomic<bool> g_interrupted{false};
extern "C" void onSignal(int) {
  g_interrupted.store(true);
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

double seconds(const builtin_interfaces_msg_dds__Time_& t) {
  return static_cast<double>(fromRosTime(t)) * 1e-9;
}

std::string tumLine(const builtin_interfaces_msg_dds__Time_& t, const geometry_msgs_msg_dds__Pose_& p) {
  return fmt::format("{:.9f} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g}\n", seconds(t), p.position_.x_,
                     p.position_.y_, p.position_.z_, p.orientation_.x_, p.orientation_.y_, p.orientation_.z_,
                     p.orientation_.w_);
}

const char* stateName(liwo_msg_EstimatorState s) {
  switch (s) {
    case liwo_msg_INITIALISING:
      return "initialising";
    case liwo_msg_TRACKING:
      return "tracking";
    case liwo_msg_DEGRADED:
      return "degraded";
    case liwo_msg_LOST:
      return "lost";
  }
  return "?";
}

// Prints one sample (and appends odometry/pose to the TUM file).
void show(TopicKind kind, const void* sample, std::FILE* tum) {
  if (kind == TopicKind::kOdometry) {
    const auto& m = *static_cast<const nav_msgs_msg_dds__Odometry_*>(sample);
    const auto& p = m.pose_.pose_;
    const auto& v = m.twist_.twist_.linear_;
    std::printf("odometry t=%.9f %s->%s p=(%.3f %.3f %.3f) q=(%.4f %.4f %.4f %.4f) v=(%.3f %.3f %.3f)\n",
                seconds(m.header_.stamp_), m.header_.frame_id_, m.child_frame_id_, p.position_.x_, p.position_.y_,
                p.position_.z_, p.orientation_.x_, p.orientation_.y_, p.orientation_.z_, p.orientation_.w_, v.x_,
                v.y_, v.z_);
    if (tum != nullptr) std::fputs(tumLine(m.header_.stamp_, p).c_str(), tum);
  } else if (kind == TopicKind::kPose) {
    const auto& m = *static_cast<const geometry_msgs_msg_dds__PoseStamped_*>(sample);
    const auto& p = m.pose_;
    std::printf("pose t=%.9f %s p=(%.3f %.3f %.3f) q=(%.4f %.4f %.4f %.4f)\n", seconds(m.header_.stamp_),
                m.header_.frame_id_, p.position_.x_, p.position_.y_, p.position_.z_, p.orientation_.x_,
                p.orientation_.y_, p.orientation_.z_, p.orientation_.w_);
    if (tum != nullptr) std::fputs(tumLine(m.header_.stamp_, p).c_str(), tum);
  } else {
    const auto& m = *static_cast<const liwo_msg_Status*>(sample);
    std::printf(
        "status %s (%s) processed %llu dropped %llu misses %llu latency p50 %.1f p95 %.1f p99 %.1f max %.1f ms",
        stateName(m.state), m.mode, static_cast<unsigned long long>(m.sweeps_processed),
        static_cast<unsigned long long>(m.sweeps_dropped), static_cast<unsigned long long>(m.deadline_misses),
        m.latency_p50_ms, m.latency_p95_ms, m.latency_p99_ms, m.latency_max_ms);
    for (uint32_t i = 0; i < m.sensors._length; ++i) {
      const auto& s = m.sensors._buffer[i];
      std::printf(" | %s %.1f Hz q %u/%u", s.name, s.rate_hz, s.queue_depth, s.queue_capacity);
      if (s.rejected + s.lost + s.clock_jumps > 0)
        std::printf(" rejected %llu lost %llu clock jumps %llu", static_cast<unsigned long long>(s.rejected),
                    static_cast<unsigned long long>(s.lost), static_cast<unsigned long long>(s.clock_jumps));
    }
    std::printf(" | rejected %llu late %llu poses %llu degeneracy %.1f",
                static_cast<unsigned long long>(m.sweeps_rejected), static_cast<unsigned long long>(m.late_inputs),
                static_cast<unsigned long long>(m.poses_published), m.degeneracy_min_eigenvalue);
    for (uint32_t i = 0; i < m.rejections._length; ++i)
      std::printf(" %s=%llu", m.rejections._buffer[i].reason,
                  static_cast<unsigned long long>(m.rejections._buffer[i].count));
    std::printf("%s%s\n", m.message[0] != '\0' ? " | " : "", m.message);
    if (m.last_sweep_seq != 0) {
      // The last sweep through the stages, relative to its last packet (ms; '-' = stage not reached).
      const auto rel = [&](long long t) {
        return t == 0 ? std::string("-")
                      : fmt::format("{:.2f}", static_cast<double>(t - m.last_last_packet_ns) * 1e-6);
      };
      std::printf(
          "  last sweep %llu (%llu points, %s): assembled %s dequeued %s inputs %s preprocessed %s "
          "optimised %s map %s published %s ms, cpu %.2f ms\n",
          static_cast<unsigned long long>(m.last_sweep_seq), static_cast<unsigned long long>(m.last_points),
          m.last_outcome, rel(m.last_assembled_ns).c_str(), rel(m.last_dequeued_ns).c_str(),
          rel(m.last_inputs_ready_ns).c_str(), rel(m.last_preprocessed_ns).c_str(),
          rel(m.last_optimised_ns).c_str(), rel(m.last_map_updated_ns).c_str(), rel(m.last_published_ns).c_str(),
          static_cast<double>(m.last_cpu_ns) * 1e-6);
    }
    if (m.stages._length > 0) {
      std::printf("  stages p50/p99 ms:");
      for (uint32_t i = 0; i < m.stages._length; ++i)
        std::printf(" %s %.2f/%.2f", m.stages._buffer[i].name, m.stages._buffer[i].p50_ms,
                    m.stages._buffer[i].p99_ms);
      std::printf("\n");
    }
  }
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"liwo-echo: print or record liwod's DDS topics"};
  int domain = 0;
  std::string topic, type, tum_path;
  int count = 0;
  double timeout_s = 0.0;
  app.add_option("--domain", domain, "DDS domain id")->check(CLI::Range(0, 230));
  app.add_option("--topic", topic, "DDS topic, e.g. rt/liwo/odometry")->required();
  app.add_option("--type", type, "odometry | pose | status (default: from the topic name)")
      ->check(CLI::IsMember({"odometry", "pose", "status"}));
  app.add_option("--count", count, "stop after N messages (0: until timeout or Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--timeout", timeout_s, "give up after S seconds (0: never)")->check(CLI::NonNegativeNumber);
  app.add_option("--tum", tum_path, "append odometry/pose as TUM lines 't x y z qx qy qz qw' to this file");
  CLI11_PARSE(app, argc, argv);

  if (type.empty()) {
    for (const char* t : {"odometry", "pose", "status"})
      if (endsWith(topic, t)) type = t;
    if (type.empty()) {
      std::fprintf(stderr, "liwo-echo: cannot infer the type of '%s'; give --type\n", topic.c_str());
      return 2;
    }
  }
  const TopicKind kind = type == "odometry" ? TopicKind::kOdometry
                         : type == "pose"   ? TopicKind::kPose
                                            : TopicKind::kStatus;
  std::FILE* tum = nullptr;
  if (!tum_path.empty()) {
    if (kind == TopicKind::kStatus) {
      std::fprintf(stderr, "liwo-echo: --tum needs an odometry or pose topic\n");
      return 2;
    }
    tum = std::fopen(tum_path.c_str(), "w");
    if (tum == nullptr) {
      std::fprintf(stderr, "liwo-echo: cannot write %s\n", tum_path.c_str());
      return 2;
    }
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);

  const dds_entity_t participant = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  if (participant < 0) {
    std::fprintf(stderr, "liwo-echo: DDS participant: %s\n", dds_strretcode(participant));
    return 2;
  }
  dds_qos_t* qos = createTopicQos(kind);
  const dds_entity_t t = dds_create_topic(participant, topicDescriptor(kind), topic.c_str(), qos, nullptr);
  // A deeper reader history than the writer's keep-last: the IMU-rate pose arrives faster than we wake up, and
  // a recorder must not lose samples on its own side (history is not part of QoS matching).
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1000);
  const dds_entity_t reader = t < 0 ? t : dds_create_reader(participant, t, qos, nullptr);
  dds_delete_qos(qos);
  if (reader < 0) {
    std::fprintf(stderr, "liwo-echo: DDS reader on %s: %s\n", topic.c_str(), dds_strretcode(reader));
    dds_delete(participant);
    return 2;
  }

  const auto start = std::chrono::steady_clock::now();
  int received = 0;
  const dds_entity_t waitset = dds_create_waitset(participant);
  const dds_entity_t cond = dds_create_readcondition(reader, DDS_ANY_STATE);
  dds_waitset_attach(waitset, cond, 0);
  while (!g_interrupted.load() && (count == 0 || received < count)) {
    if (timeout_s > 0.0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > timeout_s)
      break;
    dds_waitset_wait(waitset, nullptr, 0, DDS_MSECS(100));
    void* samples[16] = {nullptr};
    dds_sample_info_t infos[16];
    const dds_return_t n = dds_take(reader, samples, infos, 16, 16);
    for (dds_return_t i = 0; i < n && (count == 0 || received < count); ++i) {
      if (!infos[i].valid_data) continue;
      show(kind, samples[i], tum);
      ++received;
    }
    if (n > 0) dds_return_loan(reader, samples, n);
  }
  if (tum != nullptr) std::fclose(tum);
  dds_delete(participant);
  if (count > 0 ? received >= count : received > 0) return 0;
  std::fprintf(stderr, "liwo-echo: %d of %d messages on %s before the timeout\n", received, count, topic.c_str());
  return 1;
}
