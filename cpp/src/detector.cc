#include "pas/detector.h"

#include <cmath>
#include <stdexcept>

namespace pas {

void DetectorParams::validate() const {
  validate_fields(*this, "detector.");
  auto upper = [](double x, double x_max, const char* name) {
    require(x_max == -1.0 || x_max >= x, name, "-1 (fixed) or >= its lower end", x_max);
  };
  upper(miss_prob, miss_prob_max, "detector.miss_prob_max");
  upper(false_positives, false_positives_max, "detector.false_positives_max");
  upper(position_noise, position_noise_max, "detector.position_noise_max");
  upper(latency_steps, latency_steps_max, "detector.latency_steps_max");
}

DetectorParams DetectorParams::drawn(const double u[4]) const {
  DetectorParams out;
  auto level = [](double x, double x_max, double v) { return x_max >= 0.0 ? x + v * (x_max - x) : x; };
  out.miss_prob = level(miss_prob, miss_prob_max, u[0]);
  out.false_positives = level(false_positives, false_positives_max, u[1]);
  out.position_noise = level(position_noise, position_noise_max, u[2]);
  out.latency_steps = latency_steps_max >= 0
                          ? latency_steps + static_cast<int>(u[3] * (latency_steps_max - latency_steps + 1))
                          : latency_steps;
  return out;
}

Detector::Detector(const DetectorParams& params, const LaserParams& laser, double phantom_radius,
                   double phantom_range_min, double phantom_range_max)
    : params_((params.validate(), params)),
      angle_min_(laser.angle_min()),
      fov_(laser.fov),
      phantom_radius_(phantom_radius),
      phantom_range_min_(phantom_range_min),
      phantom_range_max_(phantom_range_max),
      ring_(static_cast<std::size_t>(params.max_latency()) + 1) {
  reset(0);
}

void Detector::set_levels(const DetectorParams& levels) {
  if (levels.ranged() || levels.latency_steps + 1 > static_cast<int>(ring_.size()))
    throw std::invalid_argument("Detector::set_levels: fixed levels within the pipeline expected");
  params_ = levels;
}

void Detector::reset(std::uint64_t seed) {
  rng_.reseed(seed);
  rng_.jump();
  for (auto& list : ring_) list.clear();
  head_ = 0;
  current_slot_ = -1;
}

const std::vector<Detection>& Detector::current() const {
  static const std::vector<Detection> kNone;
  return current_slot_ < 0 ? kNone : ring_[current_slot_];
}

const std::vector<Detection>& Detector::update(int step, const Vec2& robot_position,
                                               double heading, const Circle* humans,
                                               const std::uint8_t* visible, int num_humans) {
  const int slots = static_cast<int>(ring_.size());
  head_ = (head_ + 1) % slots;
  std::vector<Detection>& out = ring_[head_];
  out.clear();
  // Every visible human takes the same three draws whatever the parameters, so that across
  // fault levels of one scene a human missed at miss_prob p is missed at every larger p and
  // the noise does not depend on miss_prob (common random numbers for a fault study).
  for (int h = 0; h < num_humans; ++h) {
    if (!visible[h]) continue;
    const double u = rng_.uniform();
    const double nx = rng_.normal(), ny = rng_.normal();
    if (u < params_.miss_prob) continue;
    Circle disk = humans[h];
    if (params_.position_noise > 0.0)
      disk.center += Vec2(nx, ny) * params_.position_noise;
    out.push_back({disk, h});
  }
  const int phantoms = rng_.poisson(params_.false_positives);
  const double r0 = phantom_range_min_, r1 = phantom_range_max_;
  for (int k = 0; k < phantoms; ++k) {
    const double angle = heading + angle_min_ + fov_ * rng_.uniform();
    // Uniform by area in the annulus r0 <= r < r1.
    const double r = std::sqrt(r0 * r0 + (r1 * r1 - r0 * r0) * rng_.uniform());
    if (!(r1 > r0)) continue;
    out.push_back({{robot_position + Vec2(std::cos(angle), std::sin(angle)) * r, phantom_radius_},
                   -1});
  }
  const int k = params_.latency_steps;
  current_slot_ = step >= k ? (head_ - k + slots) % slots : -1;
  return current();
}

}  // namespace pas
