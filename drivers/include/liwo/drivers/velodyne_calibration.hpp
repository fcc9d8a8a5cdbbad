#pragma once
// Per-model Velodyne geometry and firing timing as plain data (VLP-16, VLP-32C, HDL-32E user manuals).
// "laser" is always the index of a channel in the packet's firing order; "ring" orders the lasers of a model by
// elevation, ring 0 = lowest beam.
#include <cstdint>
#include <optional>
#include <string_view>

namespace liwo::velodyne {

enum class Model { VLP16, VLP32C, HDL32E };
enum class ReturnMode { Strongest, Last, Dual };

inline constexpr int kPacketBytes = 1206;         // UDP payload of a data packet (port 2368)
inline constexpr int kPositionPacketBytes = 512;  // UDP payload of a position packet (port 8308)
inline constexpr int kBlocksPerPacket = 12;
inline constexpr int kChannelsPerBlock = 32;
inline constexpr uint16_t kBlockFlag = 0xEEFF;  // bytes 0xFF 0xEE read as little-endian uint16

int lasersPerSequence(Model);   // 16 or 32
int sequencesPerPacket(Model);  // 24 for VLP-16, 12 otherwise (single return)
int sequencesPerBlock(Model);   // 2 for VLP-16 (two 16-laser sequences share a block), 1 otherwise
double laserElevationDeg(Model, int laser);
double laserAzimuthOffsetDeg(Model, int laser);  // added to the sequence azimuth (Velodyne's clockwise sense)
int laserRing(Model, int laser);                 // 0 = lowest elevation
int64_t laserFiringOffsetNs(Model, int laser);   // from the start of its firing sequence
int64_t sequencePeriodNs(Model);                 // firing sequence incl. recharge
// Time of `laser` in single-return firing sequence `sequence_in_packet` from the packet's first firing.
int64_t firingOffsetNs(Model, int sequence_in_packet, int laser);
// Firing sequences one packet covers in the given mode (dual: each firing appears twice).
int firingsPerPacket(Model, ReturnMode);
int64_t packetDurationNs(Model, ReturnMode);
double distanceResolutionM(Model);  // 2 mm (VLP-16, HDL-32E), 4 mm (VLP-32C, range 200 m)

uint8_t productId(Model);  // factory byte 2: 0x22, 0x28, 0x21
std::optional<Model> modelFromProductId(uint8_t);
uint8_t returnModeByte(ReturnMode);  // factory byte 1: 0x37, 0x38, 0x39
std::optional<ReturnMode> returnModeFromByte(uint8_t);
std::string_view modelName(Model);
std::optional<Model> modelFromName(std::string_view);  // "VLP16"/"VLP-16", "VLP32C"/"VLP-32C", "HDL32E"/"HDL-32E"

}  // namespace liwo::velodyne
