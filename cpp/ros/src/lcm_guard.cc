#include "pas_ros/lcm_guard.h"

#include <cmath>
#include <cstring>

namespace pas_ros {

namespace {

std::int64_t read_be64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return static_cast<std::int64_t>(v);
}
std::int32_t read_be32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v = (v << 8) | p[i];
  return static_cast<std::int32_t>(v);
}

template <typename T>
bool fingerprint_ok(const std::uint8_t* p) {
  return read_be64(p) == T::getHash();
}

// Encoded size of T with every variable-length array empty (computed once).
template <typename T>
std::size_t fixed_size() {
  static const std::size_t n = static_cast<std::size_t>(T().getEncodedSize());
  return n;
}

bool finite_all(std::initializer_list<double> xs) {
  for (double x : xs)
    if (!std::isfinite(x)) return false;
  return true;
}

template <typename T>
DecodeError common(const T& m) {
  if (m.schema_version != kSchemaVersion) return DecodeError::kSchema;
  if (m.seq < 1 || m.utime < 0 || (m.kinematics != 0 && m.kinematics != 1))
    return DecodeError::kOutOfRange;
  return DecodeError::kOk;
}

}  // namespace

const char* decode_error_name(DecodeError e) {
  switch (e) {
    case DecodeError::kOk: return "ok";
    case DecodeError::kTruncated: return "truncated";
    case DecodeError::kWrongType: return "wrong_type";
    case DecodeError::kBadSize: return "bad_size";
    case DecodeError::kBadLength: return "bad_length";
    case DecodeError::kSchema: return "schema_version";
    case DecodeError::kNonFinite: return "non_finite";
    case DecodeError::kOutOfRange: return "out_of_range";
    default: return "?";
  }
}

std::uint64_t RejectCounts::total() const {
  std::uint64_t t = 0;
  for (auto n : by_reason) t += n;
  return t;
}

DecodeError decode_velocity_cmd(const void* data, std::size_t size, pas_lcm::velocity_cmd_t* out) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  if (p == nullptr || size < 8) return DecodeError::kTruncated;
  if (!fingerprint_ok<pas_lcm::velocity_cmd_t>(p)) return DecodeError::kWrongType;
  if (size != fixed_size<pas_lcm::velocity_cmd_t>()) return DecodeError::kBadSize;
  if (out->decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
    return DecodeError::kBadSize;
  if (const DecodeError e = common(*out); e != DecodeError::kOk) return e;
  if (!finite_all({out->vx, out->vy, out->v, out->omega, double(out->inference_ms)}))
    return DecodeError::kNonFinite;
  for (double x : {out->vx, out->vy, out->v, out->omega})
    if (std::abs(x) > 100.0) return DecodeError::kOutOfRange;
  if (out->obs_seq < 1 || out->obs_utime < 0) return DecodeError::kOutOfRange;
  return DecodeError::kOk;
}

DecodeError decode_observation(const void* data, std::size_t size, pas_lcm::observation_t* out) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  const std::size_t header = fixed_size<pas_lcm::observation_t>();
  if (p == nullptr || size < 8) return DecodeError::kTruncated;
  if (read_be64(p) == kObservationV1Hash) return DecodeError::kSchema;
  if (!fingerprint_ok<pas_lcm::observation_t>(p)) return DecodeError::kWrongType;
  if (size < header) return DecodeError::kTruncated;
  const std::int32_t n = read_be32(p + header - 4);  // num_cells closes the fixed part
  if (n < 0 || n > kMaxGridCells) return DecodeError::kBadLength;
  if (size != header + static_cast<std::size_t>(n)) return DecodeError::kBadSize;
  if (out->decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
    return DecodeError::kBadSize;
  if (const DecodeError e = common(*out); e != DecodeError::kOk) return e;
  if (!finite_all({out->x, out->y, out->theta, out->vx, out->vy, out->v, out->omega, out->goal_x,
                   out->goal_y, out->obs_orca_action[0], out->obs_orca_action[1], out->time_step,
                   out->resolution}))
    return DecodeError::kNonFinite;
  if (std::abs(out->obs_orca_action[0]) > 100.0 || std::abs(out->obs_orca_action[1]) > 100.0)
    return DecodeError::kOutOfRange;
  if (!(out->time_step > 0 && out->time_step <= 10 && out->resolution > 0 &&
        out->resolution <= 10))
    return DecodeError::kOutOfRange;
  if (out->num_frames < 1 || out->num_frames > 64 || out->rows < 8 || out->rows > 1024 ||
      out->cols < 8 || out->cols > 1024)
    return DecodeError::kOutOfRange;
  if (static_cast<std::int64_t>(out->num_frames) * out->rows * out->cols != n)
    return DecodeError::kBadLength;
  for (std::uint8_t c : out->grid)
    if (c > 2) return DecodeError::kOutOfRange;
  return DecodeError::kOk;
}

DecodeError decode_heartbeat(const void* data, std::size_t size, pas_lcm::heartbeat_t* out) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  if (p == nullptr || size < 8) return DecodeError::kTruncated;
  if (!fingerprint_ok<pas_lcm::heartbeat_t>(p)) return DecodeError::kWrongType;
  if (size != fixed_size<pas_lcm::heartbeat_t>()) return DecodeError::kBadSize;
  if (out->decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
    return DecodeError::kBadSize;
  if (const DecodeError e = common(*out); e != DecodeError::kOk) return e;
  if (out->state < 0 || out->state > 3 || out->answered < 0 || out->skipped < 0 ||
      out->rejected < 0)
    return DecodeError::kOutOfRange;
  if (!finite_all({out->latency_p50_ms, out->latency_p99_ms, out->latency_max_ms}))
    return DecodeError::kNonFinite;
  return DecodeError::kOk;
}

}  // namespace pas_ros
