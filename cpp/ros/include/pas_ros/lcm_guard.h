// Guarded decoding of pas_lcm messages (RELIABILITY: lcm-gen's C++ decode resizes a vector to
// a length read from the message before checking it against the buffer, so a 60-byte message
// can allocate gigabytes or throw through LCM's C callback).
//
// Order of checks, all before the generated decode runs: fingerprint, then the exact size implied
// by the message's own length fields (read at their fixed offsets, bounded first), then the
// generated decode (now safe), then meaning: schema version, finite values, ranges. Nothing throws.
#pragma once

#include <array>
#include <cstdint>

#include "pas_lcm/heartbeat_t.hpp"
#include "pas_lcm/observation_t.hpp"
#include "pas_lcm/velocity_cmd_t.hpp"

namespace pas_ros {

// The layout version of the pas_lcm message set (msgs/*.lcm): 2 since observation_t carries
// obs-orca's action.
constexpr std::int32_t kSchemaVersion = 2;
// The fingerprint of version 1's observation_t (no obs_orca_action): such a message is rejected
// as kSchema (an old driver or replay log), not as another type.
constexpr std::int64_t kObservationV1Hash = 0x11b62bbf710401dcLL;
constexpr std::int32_t kMaxGridCells = 64 * 1024 * 1024;

enum class DecodeError : int {
  kOk = 0,
  kTruncated,    // shorter than its fixed part
  kWrongType,    // fingerprint of another type
  kBadSize,      // size differs from what the message's own lengths imply
  kBadLength,    // a length field out of bounds or inconsistent
  kSchema,       // schema_version differs, or an observation_t of version 1
  kNonFinite,    // NaN or inf in a float field
  kOutOfRange,   // a value outside its documented range
  kCount
};
const char* decode_error_name(DecodeError e);

DecodeError decode_velocity_cmd(const void* data, std::size_t size, pas_lcm::velocity_cmd_t* out);
DecodeError decode_observation(const void* data, std::size_t size, pas_lcm::observation_t* out);
DecodeError decode_heartbeat(const void* data, std::size_t size, pas_lcm::heartbeat_t* out);

// Counts of rejected messages by reason.
struct RejectCounts {
  std::array<std::uint64_t, static_cast<int>(DecodeError::kCount)> by_reason{};
  std::uint64_t total() const;
  void add(DecodeError e) { ++by_reason[static_cast<int>(e)]; }
};

}  // namespace pas_ros
