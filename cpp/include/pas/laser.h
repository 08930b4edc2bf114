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

#include "pas/geometry.h"

namespace pas {

struct LaserParams {
  int num_beams = 1440;               // beams per scan, >= 1
  double fov = 6.283185307179586;     // angular field of view [rad], in (0, 2*pi]
  double range_min = 0.0;             // shorter returns are invalid [m], >= 0
  double range_max = 25.0;            // no return beyond this [m], > range_min

  // Beam spacing: a full circle is split into num_beams sectors (no duplicated beam at +pi);
  // a partial field of view puts the first and last beams on its edges.
  double angle_increment() const;
  double angle_min() const;
  void validate() const;  // throws std::invalid_argument naming the parameter
};

class Laser {
 public:
  explicit Laser(const LaserParams& params);

  const LaserParams& params() const { return params_; }

  // Casts one scan from `origin` with the sensor x axis at `heading` (world frame).
  // ranges: num_beams values [m]; hit_ids (optional, may be null): index into `disks` of the disk
  // that gave each return, -1 for none or a segment. A sensor inside a disk reads 0 on every beam.
  void scan(const Vec2& origin, double heading, const Circle* disks, int num_disks,
            const Segment* segments, int num_segments, float* ranges,
            std::int16_t* hit_ids) const;

 private:
  LaserParams params_;
  std::vector<double> cos_, sin_;  // beam directions in the sensor frame
};

}  // namespace pas
