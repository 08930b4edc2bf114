// libFuzzer harness of the guarded C++ LCM decoders (cpp/ros/src/lcm_guard.cc).
//
// Built three times by run_fuzzers.sh, with PAS_FUZZ_TYPE = 0 (observation_t), 1 (velocity_cmd_t)
// or 2 (heartbeat_t) choosing the decoder whose accepted messages are checked in depth; every
// input also goes through the other two decoders. Any crash, sanitizer report, allocation over
// -malloc_limit_mb or violated post-condition (__builtin_trap) is a finding.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "pas_ros/lcm_guard.h"

#ifndef PAS_FUZZ_TYPE
#define PAS_FUZZ_TYPE 0
#endif

namespace {

void require(bool ok) {
  if (!ok) __builtin_trap();
}

void check(const pas_lcm::observation_t& m) {
  require(m.schema_version == pas_ros::kSchemaVersion && m.seq >= 1 && m.utime >= 0);
  for (double v : {m.x, m.y, m.theta, m.vx, m.vy, m.v, m.omega, m.goal_x, m.goal_y, m.time_step,
                   m.resolution})
    require(std::isfinite(v));
  require(static_cast<std::int64_t>(m.num_frames) * m.rows * m.cols == m.num_cells);
  require(static_cast<std::int64_t>(m.grid.size()) == m.num_cells);
  for (std::uint8_t c : m.grid) require(c <= 2);
}

void check(const pas_lcm::velocity_cmd_t& m) {
  require(m.schema_version == pas_ros::kSchemaVersion && m.seq >= 1 && m.obs_seq >= 1);
  for (double v : {m.vx, m.vy, m.v, m.omega}) require(std::isfinite(v) && std::abs(v) <= 100.0);
  require(m.kinematics == 0 || m.kinematics == 1);
}

void check(const pas_lcm::heartbeat_t& m) {
  require(m.schema_version == pas_ros::kSchemaVersion && m.state >= 0 && m.state <= 3);
  require(m.answered >= 0 && m.skipped >= 0 && m.rejected >= 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pas_lcm::observation_t obs;
  pas_lcm::velocity_cmd_t cmd;
  pas_lcm::heartbeat_t hb;
  const auto eo = pas_ros::decode_observation(data, size, &obs);
  const auto ec = pas_ros::decode_velocity_cmd(data, size, &cmd);
  const auto eh = pas_ros::decode_heartbeat(data, size, &hb);
  // At most one type can claim a buffer (fingerprints differ).
  require((eo == pas_ros::DecodeError::kOk) + (ec == pas_ros::DecodeError::kOk) +
              (eh == pas_ros::DecodeError::kOk) <= 1);
  if (PAS_FUZZ_TYPE == 0 && eo == pas_ros::DecodeError::kOk) check(obs);
  if (PAS_FUZZ_TYPE == 1 && ec == pas_ros::DecodeError::kOk) check(cmd);
  if (PAS_FUZZ_TYPE == 2 && eh == pas_ros::DecodeError::kOk) check(hb);
  require(pas_ros::decode_error_name(eo) != nullptr);
  return 0;
}
