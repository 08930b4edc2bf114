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
    cos_f_.push_back(static_cast<float>(cos_[k]));
    sin_f_.push_back(static_cast<float>(sin_[k]));
  }
}

void Laser::scan(const Vec2& origin, double heading, const Circle* disks, int num_disks,
                 const Segment* segments, int num_segments, float* ranges,
                 std::int16_t* hit_ids, std::int16_t* segment_ids) const {
  const int n = params_.num_beams;
  // Ids 0..32767 fit the int16 output; more would wrap into other disks' ids.
  require(!hit_ids || num_disks <= std::numeric_limits<std::int16_t>::max() + 1,
          "Laser::scan: number of disks with hit ids", "<= 32768", num_disks);
  require(!segment_ids || num_segments <= std::numeric_limits<std::int16_t>::max() + 1,
          "Laser::scan: number of segments with segment ids", "<= 32768", num_segments);
  // Ranges are compared in double and stored as float; returns beyond range_max are never
  // stored, so untouched beams keep +inf.
  const float inf = std::numeric_limits<float>::infinity();
  std::fill(ranges, ranges + n, inf);
  if (hit_ids) std::fill(hit_ids, hit_ids + n, std::int16_t{-1});
  if (segment_ids) std::fill(segment_ids, segment_ids + n, std::int16_t{-1});
  if (!origin.allFinite() || !std::isfinite(heading)) {
    // No pose, no scan: every beam unknown (REP-117 NaN).
    std::fill(ranges, ranges + n, std::numeric_limits<float>::quiet_NaN());
    return;
  }
  cast_disks(origin, heading, disks, num_disks, ranges, hit_ids);
  cast_segments(origin, heading, segments, num_segments, ranges, hit_ids, segment_ids);
}

void Laser::cast_disks(const Vec2& origin, double heading, const Circle* disks, int num_disks,
                       float* ranges, std::int16_t* hit_ids) const {
  const int n = params_.num_beams;
  const double rmax = params_.range_max;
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
}

void Laser::cast_segments(const Vec2& origin, double heading, const Segment* segments,
                          int num_segments, float* ranges, std::int16_t* hit_ids,
                          std::int16_t* segment_ids) const {
  const int n = params_.num_beams;
  const double rmax = params_.range_max;
  const double ch = std::cos(heading), sh = std::sin(heading);
  const double a0 = params_.angle_min(), inc = params_.angle_increment();
  const bool full = params_.fov >= kTwoPi - kFullCircleTolerance;
  for (int s = 0; s < num_segments; ++s) {
    const Vec2 aw = segments[s].a - origin, bw = segments[s].b - origin;
    const double ax = ch * aw.x() + sh * aw.y(), ay = -sh * aw.x() + ch * aw.y();
    const double bx = ch * bw.x() + sh * bw.y(), by = -sh * bw.x() + ch * bw.y();
    const double ex = bx - ax, ey = by - ay;
    // A ray can hit the segment only between the bearings of its ends (the shorter way round):
    // visit that index range with a beam of margin. All beams when the sensor is on the
    // segment's line between its ends, or the field of view is partial.
    long k_lo = 0, k_hi = n - 1;
    if (full) {
      const double ta = std::atan2(ay, ax), tb = std::atan2(by, bx);
      double span = tb - ta;
      if (span > kPi) span -= kTwoPi;
      if (span < -kPi) span += kTwoPi;
      const double width = std::abs(span);
      if (width < kPi - 1e-9 && ax * ax + ay * ay > 0.0 && bx * bx + by * by > 0.0) {
        const double from = (span >= 0.0 ? ta : tb) - a0;
        k_lo = static_cast<long>(std::floor(from / inc)) - 1;
        k_hi = static_cast<long>(std::ceil((from + width) / inc)) + 1;
      }
    }
    // The visited range as at most two runs of consecutive beams (it may wrap past beam 0).
    const long first = ((k_lo % n) + n) % n, count = std::min<long>(k_hi - k_lo + 1, n);
    const long run1 = std::min<long>(count, n - first);
    cast_segment_run(ax, ay, ex, ey, rmax, static_cast<int>(first),
                     static_cast<int>(first + run1), s, ranges, hit_ids, segment_ids);
    if (count > run1)
      cast_segment_run(ax, ay, ex, ey, rmax, 0, static_cast<int>(count - run1), s, ranges, hit_ids,
                       segment_ids);
  }
}

void Laser::cast_segment_run(double ax, double ay, double ex, double ey, double rmax, int k0,
                             int k1, int s, float* ranges, std::int16_t* hit_ids,
                             std::int16_t* segment_ids) const {
  // Single precision, four beams per instruction: a return is stored as a float anyway.
  const float* cs = cos_f_.data();
  const float* sn = sin_f_.data();
  const float fax = static_cast<float>(ax), fay = static_cast<float>(ay);
  const float fex = static_cast<float>(ex), fey = static_cast<float>(ey);
  const float t_num = static_cast<float>(ax * ey - ay * ex), fmax = static_cast<float>(rmax);
  const float inf = std::numeric_limits<float>::infinity();
  // In chunks: first the range at which every beam meets the segment (+inf where it misses), a
  // loop without branches that the compiler vectorises; then the nearer ones are kept.
  constexpr int kChunk = 256;
  float hit[kChunk];
  for (int c0 = k0; c0 < k1; c0 += kChunk) {
    const int c1 = std::min(k1, c0 + kChunk);
    for (int k = c0; k < c1; ++k) {
      // Solve t*u = a + s*e for t >= 0, s in [0, 1]; a parallel (grazing) beam sees no
      // thickness.
      const float den = cs[k] * fey - sn[k] * fex;
      const float inv = 1.0f / den;
      const float t = t_num * inv;
      const float sp = (fax * sn[k] - fay * cs[k]) * inv;
      const bool meets = (std::abs(den) >= 1e-12f) & (t >= 0.0f) & (sp >= 0.0f) & (sp <= 1.0f) &
                         (t <= fmax);  // & not &&: no branches
      hit[k - c0] = meets ? t : inf;
    }
    if (hit_ids && segment_ids) {  // the simulator's case, without branches
      const std::int16_t id = static_cast<std::int16_t>(s);
      for (int k = c0; k < c1; ++k) {
        const bool nearer = hit[k - c0] < ranges[k];
        ranges[k] = nearer ? hit[k - c0] : ranges[k];
        hit_ids[k] = nearer ? std::int16_t{-1} : hit_ids[k];
        segment_ids[k] = nearer ? id : segment_ids[k];
      }
      continue;
    }
    for (int k = c0; k < c1; ++k) {
      if (hit[k - c0] < ranges[k]) {
        ranges[k] = hit[k - c0];
        if (hit_ids) hit_ids[k] = -1;
        if (segment_ids) segment_ids[k] = static_cast<std::int16_t>(s);
      }
    }
  }
}

}  // namespace pas
