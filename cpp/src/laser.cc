#include "pas/laser.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace pas {

double min_distance_along(const Vec2& p0, const Vec2& p1) {
  const Vec2 d = p1 - p0;
  const double dd = d.squaredNorm();
  double t = dd > 0.0 ? -p0.dot(d) / dd : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return (p0 + t * d).norm();
}

double LaserParams::angle_increment() const {
  return fov >= kTwoPi - kFullCircleTolerance ? kTwoPi / num_beams
                                              : (num_beams > 1 ? fov / (num_beams - 1) : 0.0);
}

double LaserParams::angle_min() const {
  return fov >= kTwoPi - kFullCircleTolerance ? -kTwoPi / 2 : -fov / 2;
}

void LaserParams::validate() const {
  validate_fields(*this, "laser.");
  // A partial field of view puts beams on both edges, so it needs two (one has no spacing).
  require(fov >= kTwoPi - kFullCircleTolerance || num_beams >= 2, "laser.num_beams",
          ">= 2 for a partial field of view (fov < 2*pi)", num_beams);
  require(range_max > range_min, "laser.range_max", "> range_min", range_max);
}

Laser::Laser(const LaserParams& params) : params_(params) {
  params_.validate();
  cos_.resize(params_.num_beams);
  sin_.resize(params_.num_beams);
  const double a0 = params_.angle_min(), inc = params_.angle_increment();
  for (int k = 0; k < params_.num_beams; ++k) {
    cos_[k] = std::cos(a0 + k * inc);
    sin_[k] = std::sin(a0 + k * inc);
  }
}

void Laser::scan(const Vec2& origin, double heading, const Circle* disks, int num_disks,
                 const Segment* segments, int num_segments, float* ranges,
                 std::int16_t* hit_ids) const {
  const int n = params_.num_beams;
  // Ids 0..32767 fit the int16 output; more would wrap into other disks' ids.
  require(!hit_ids || num_disks <= std::numeric_limits<std::int16_t>::max() + 1,
          "Laser::scan: number of disks with hit ids", "<= 32768", num_disks);
  // Ranges are compared in double and stored as float; returns beyond range_max are never
  // stored, so untouched beams keep +inf.
  const float inf = std::numeric_limits<float>::infinity();
  const double rmax = params_.range_max;
  std::fill(ranges, ranges + n, inf);
  if (hit_ids) std::fill(hit_ids, hit_ids + n, std::int16_t{-1});
  if (!origin.allFinite() || !std::isfinite(heading)) {
    // No pose, no scan: every beam unknown (REP-117 NaN).
    std::fill(ranges, ranges + n, std::numeric_limits<float>::quiet_NaN());
    return;
  }

  const double ch = std::cos(heading), sh = std::sin(heading);
  const double a0 = params_.angle_min(), inc = params_.angle_increment();
  const bool full = params_.fov >= kTwoPi - kFullCircleTolerance;

  for (int i = 0; i < num_disks; ++i) {
    // Disk centre in the sensor frame.
    const Vec2 dw = disks[i].center - origin;
    const double cx = ch * dw.x() + sh * dw.y();
    const double cy = -sh * dw.x() + ch * dw.y();
    const double r = disks[i].radius;
    const double d2 = cx * cx + cy * cy;
    if (!(r > 0.0) || !std::isfinite(d2)) continue;  // no disk, or a corrupt or absurdly far one
    if (d2 <= r * r) {
      // Sensor inside the disk: every beam is blocked at once.
      std::fill(ranges, ranges + n, 0.0f);
      if (hit_ids) std::fill(hit_ids, hit_ids + n, static_cast<std::int16_t>(i));
      break;
    }
    const double d = std::sqrt(d2);
    if (d - r >= params_.range_max) continue;
    // Only beams inside the tangent cone can hit: visit that index range (one beam of margin).
    const double bearing = std::atan2(cy, cx);
    const double half = std::asin(std::min(1.0, r / d));
    long k_lo = static_cast<long>(std::floor((bearing - half - a0) / inc)) - 1;
    long k_hi = static_cast<long>(std::ceil((bearing + half - a0) / inc)) + 1;
    if (k_hi - k_lo + 1 > n) { k_lo = 0; k_hi = n - 1; }
    for (long kk = k_lo; kk <= k_hi; ++kk) {
      long k = kk;
      if (full) {
        k %= n;
        if (k < 0) k += n;
      } else if (k < 0 || k >= n) {
        continue;
      }
      // Ray-circle intersection along the unit direction u: t = u.c - sqrt(r^2 - |c x u|^2).
      const double proj = cos_[k] * cx + sin_[k] * cy;
      if (proj <= 0.0) continue;
      const double perp = cos_[k] * cy - sin_[k] * cx;
      const double disc = r * r - perp * perp;
      if (disc < 0.0) continue;
      const double t = proj - std::sqrt(disc);
      if (t <= rmax && t < ranges[k]) {
        ranges[k] = static_cast<float>(t);
        if (hit_ids) hit_ids[k] = static_cast<std::int16_t>(i);
      }
    }
  }

  for (int s = 0; s < num_segments; ++s) {
    const Vec2 aw = segments[s].a - origin, bw = segments[s].b - origin;
    const double ax = ch * aw.x() + sh * aw.y(), ay = -sh * aw.x() + ch * aw.y();
    const double bx = ch * bw.x() + sh * bw.y(), by = -sh * bw.x() + ch * bw.y();
    const double ex = bx - ax, ey = by - ay;
    for (int k = 0; k < n; ++k) {
      // Solve t*u = a + s*e for t >= 0, s in [0, 1].
      const double ux = cos_[k], uy = sin_[k];
      const double den = ux * ey - uy * ex;
      if (std::abs(den) < 1e-15) continue;  // parallel: a grazing beam sees no thickness
      const double t = (ax * ey - ay * ex) / den;
      const double sp = (ax * uy - ay * ux) / den;
      if (t >= 0.0 && sp >= 0.0 && sp <= 1.0 && t <= rmax && t < ranges[k]) {
        ranges[k] = static_cast<float>(t);
        if (hit_ids) hit_ids[k] = -1;
      }
    }
  }
}

}  // namespace pas
