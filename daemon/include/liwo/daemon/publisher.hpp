#pragma once
// Owns the DDS participant, topics and writers of liwod. Writes never block (keep-last histories), so the
// estimator thread may call them directly. Network interfaces and peers come from $CYCLONEDDS_URI.
#include <dds/dds.h>

#include <liwo/daemon/config.hpp>
#include <liwo/daemon/dds_topics.hpp>
#include <liwo/daemon/status.hpp>
#include <string>

namespace liwo::daemon {

class Publisher {
 public:
  // Throws std::runtime_error naming the failing DDS call.
  explicit Publisher(const DdsConfig& cfg);
  ~Publisher();
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  // Each returns false when the DDS write failed.
  bool publishOdometry(const OdometryOut& odom);
  bool publishPose(const OdometryOut& odom);
  bool publishStatus(const StatusReport& report);

  // Number of readers currently matched on each topic (for tests and diagnostics).
  uint32_t matchedReaders(TopicKind kind) const;

 private:
  dds_entity_t writerOf(TopicKind kind) const;
  dds_entity_t participant_ = 0;
  dds_entity_t odom_writer_ = 0;
  dds_entity_t pose_writer_ = 0;
  dds_entity_t status_writer_ = 0;
  std::string frame_id_;
  std::string child_frame_id_;
};

}  // namespace liwo::daemon
