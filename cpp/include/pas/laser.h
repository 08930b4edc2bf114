// A simulated 2D laser scanner (RPLIDAR A3-like by default) cast against person disks and
// obstacle segments.
//
// Conventions follow REP-117 / sensor_msgs/LaserScan: beam k points at
//   angle_min + k * angle_increment   in the sensor frame (x forward, counter-clockwise positive),
// the sensor frame is the robot frame (origin at the robot centre, x along its heading), a beam
// that hits nothing within range_max reads +inf.
#pragma once

#include <cstdint>
#include <vector>

#include "pas/common.h"
#include "pas/geometry.h"

namespace pas {

struct LaserParams {
  int num_beams = 1440;               // beams per scan, >= 1
  double fov = kTwoPi;                // angular field of view [rad], in (0, 2*pi]
  double range_min = 0.0;             // shorter returns are invalid [m], >= 0
  double range_max = 25.0;            // no return beyond this [m], > range_min

  // Beam spacing: a full circle is split into num_beams sectors (no duplicated beam at +pi);
  // a partial field of view puts the first and last beams on its edges.
  double angle_increment() const;
  double angle_min() const;
  void validate() const;  // throws std::invalid_argument naming the parameter

  // The parameter table: f(key, field, rule) for every field, in the order of the dict keys.
  // validate(), the Python dict readers and pas._core.env_param_spec() all read it.
  template <typename Self, typename F>
  static void for_each_field(Self& self, F&& f) {
    f("num_beams", self.num_beams, ParamRule::in(1, 1 << 20));
    f("fov", self.fov, ParamRule::above_up_to(0.0, kTwoPi + 1e-9));
    f("range_min", self.range_min, ParamRule::at_least(0.0));
    f("range_max", self.range_max, ParamRule::above(0.0));  // and > range_min
  }
};

class Laser {
 public:
  explicit Laser(const LaserParams& params);

  const LaserParams& params() const { return params_; }

  // Casts one scan from `origin` with the sensor x axis at `heading` (world frame).
  // ranges: num_beams values [m]; hit_ids (optional, may be null): index into `disks` of the disk
  // that gave each return, -1 for none or a segment; segment_ids (optional): index into
  // `segments` of the segment that gave each return, -1 for none or a disk. A sensor inside a
  // disk reads 0 on every beam.
  void scan(const Vec2& origin, double heading, const Circle* disks, int num_disks,
            const Segment* segments, int num_segments, float* ranges, std::int16_t* hit_ids,
            std::int16_t* segment_ids = nullptr) const;

 private:
  void cast_disks(const Vec2& origin, double heading, const Circle* disks, int num_disks,
                  float* ranges, std::int16_t* hit_ids) const;
  void cast_segments(const Vec2& origin, double heading, const Segment* segments,
                     int num_segments, float* ranges, std::int16_t* hit_ids,
                     std::int16_t* segment_ids) const;
  // Segment s (a, e = b - a in the sensor frame) against the beams k0 .. k1 - 1.
  void cast_segment_run(double ax, double ay, double ex, double ey, double rmax, int k0, int k1,
                        int s, float* ranges, std::int16_t* hit_ids,
                        std::int16_t* segment_ids) const;

  LaserParams params_;
  std::vector<double> cos_, sin_;  // beam directions in the sensor frame
  std::vector<float> cos_f_, sin_f_;  // the same in single precision (the segments' loop)
};

}  // namespace pas
