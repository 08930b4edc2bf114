#include "pas_ros/scan_conversion.h"

#include <cmath>
#include <cstring>
#include <algorithm>
#include <limits>
#include <stdexcept>

namespace pas_ros {

namespace {
constexpr double kPi = 3.14159265358979323846;
double wrap(double a) { return std::remainder(a, 2 * kPi); }
}  // namespace

std::string check_scan(const ScanData& s, double angle_max) {
  const std::size_t n = s.ranges.size();
  if (n < 2) return "fewer than 2 beams";
  if (n > 100000) return "more than 100000 beams";
  if (!std::isfinite(s.angle_min) || !std::isfinite(s.angle_increment) || !std::isfinite(angle_max))
    return "non-finite angles";
  if (std::abs(s.angle_increment) < 1e-6 || std::abs(s.angle_increment) > 1.0)
    return "angle_increment out of range";
  const double span = s.angle_increment * static_cast<double>(n - 1);
  if (std::abs(span) > 2 * kPi + std::abs(s.angle_increment))
    return "beams span more than a full turn";
  // REP-117: angle_max = angle_min + (n - 1) * increment; allow a beam of slack for drivers that
  // round differently.
  if (std::abs(s.angle_min + span - angle_max) > std::abs(s.angle_increment) * 1.5)
    return "ranges count does not match angle_min/angle_max/angle_increment";
  if (!std::isfinite(s.range_min) || !std::isfinite(s.range_max) || s.range_min < 0 ||
      s.range_max <= s.range_min)
    return "bad range_min/range_max";
  return "";
}

void resample_scan(const ScanData& s, const pas::LaserParams& out_params, double sensor_offset,
                   float* out) {
  const int nb = out_params.num_beams;
  const int n = static_cast<int>(s.ranges.size());
  const double inc = s.angle_increment;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const double full = std::abs(inc) * n >= 2 * kPi - 1e-6;
  for (int k = 0; k < nb; ++k) {
    const double a = out_params.angle_min() + k * out_params.angle_increment() - sensor_offset;
    // Index of the incoming beam nearest to angle a (mod 2 pi).
    double rel = wrap(a - s.angle_min);
    if (inc < 0 && rel > 0) rel -= 2 * kPi;
    if (inc > 0 && rel < 0) rel += 2 * kPi;
    long idx = std::lround(rel / inc);
    if (full) idx = ((idx % n) + n) % n;
    if (idx < 0 || idx >= n || std::abs(wrap(s.angle_min + idx * inc - a)) > std::abs(inc)) {
      out[k] = nan;
      continue;
    }
    const float r = s.ranges[idx];
    if (std::isnan(r)) {
      out[k] = nan;
    } else if (std::isinf(r)) {
      out[k] = r > 0 ? r : 0.0f;
    } else if (r < s.range_min || r > s.range_max) {
      out[k] = nan;
    } else {
      out[k] = r;
    }
  }
}

void static_returns(const pas::LaserParams& layout, const pas::Vec2& laser, double laser_heading,
                    const float* ranges, const std::vector<pas::Circle>& people, double margin,
                    std::int16_t* out) {
  const int nb = layout.num_beams;
  const double a0 = layout.angle_min(), inc = layout.angle_increment();
  for (int k = 0; k < nb; ++k) {
    const float r = ranges[k];
    out[k] = -1;
    if (!(r > 0.0f) || !std::isfinite(r)) continue;  // no return (NaN fails the first test)
    const double a = laser_heading + a0 + k * inc;
    const pas::Vec2 end = laser + static_cast<double>(r) * pas::Vec2(std::cos(a), std::sin(a));
    bool person = false;
    for (const pas::Circle& c : people) {
      const double grown = c.radius + margin;
      if ((end - c.center).squaredNorm() < grown * grown) {
        person = true;
        break;
      }
    }
    if (!person) out[k] = 0;
  }
}

ObservationStack::ObservationStack(const pas::GridParams& grid, const pas::LaserParams& laser,
                                   int num_frames)
    : builder_(grid, laser), frames_(num_frames) {
  if (num_frames < 1 || num_frames > 64)
    throw std::invalid_argument("num_frames must be in [1, 64], got " + std::to_string(num_frames));
  ring_.assign(static_cast<std::size_t>(num_frames) * grid.num_cells(), pas::kUnknown);
}

void ObservationStack::reset() {
  head_ = -1;
  count_ = 0;
}

void ObservationStack::push(const pas::Vec2& robot, double heading, const float* ranges,
                            const std::vector<pas::Circle>& people,
                            const std::int16_t* static_ids) {
  const std::size_t cells = builder_.params().num_cells();
  head_ = (head_ + 1) % frames_;
  std::uint8_t* frame = &ring_[head_ * cells];
  builder_.observation_from_scan(robot, heading, ranges, people.data(),
                                 static_cast<int>(people.size()), frame);
  if (static_ids)
    builder_.paint_returns(robot, heading, ranges, static_ids, pas::kOccupied, frame);
  if (count_ == 0)  // pad the stack with the first frame
    for (int k = 0; k < frames_; ++k)
      if (k != head_) std::memcpy(&ring_[k * cells], frame, cells);
  count_ = std::min(count_ + 1, frames_);
}

const std::uint8_t* ObservationStack::newest() const {
  return &ring_[static_cast<std::size_t>(head_ < 0 ? 0 : head_) * builder_.params().num_cells()];
}

void ObservationStack::copy_stack(std::uint8_t* out) const {
  const std::size_t cells = builder_.params().num_cells();
  for (int k = 0; k < frames_; ++k)
    std::memcpy(out + k * cells, &ring_[((head_ + 1 + k) % frames_) * cells], cells);
}

void to_occupancy_values(const std::uint8_t* codes, int n, std::int8_t* out) {
  for (int i = 0; i < n; ++i)
    out[i] = codes[i] == pas::kFree ? 0 : (codes[i] == pas::kOccupied ? 100 : -1);
}

}  // namespace pas_ros
