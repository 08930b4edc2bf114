// Laser scans and detections -> the policy's observation grid stack (no ROS, unit-tested).
//
// A scan is described as sensor_msgs/LaserScan does (REP-117): beam k points at
// angle_min + k * angle_increment in the laser frame; NaN = no valid reading, +inf = no return
// within range_max, -inf = an object nearer than range_min. The grid builder of the core has
// its own beam layout (pas::LaserParams); resample_scan maps the incoming beams onto it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pas/geometry.h"
#include "pas/grid.h"
#include "pas/laser.h"

namespace pas_ros {

struct ScanData {
  double angle_min = 0.0;        // [rad], laser frame
  double angle_increment = 0.0;  // [rad], != 0 (negative for a clockwise scan)
  double range_min = 0.0;        // [m]
  double range_max = 0.0;        // [m]
  std::vector<float> ranges;     // [m]
};

// "" when the scan is usable, else why not (the driver rejects and counts it).
std::string check_scan(const ScanData& s, double angle_max);

// The incoming scan on the builder's beams: out[k] is the reading of the incoming beam nearest
// in angle to builder beam k when one lies within one incoming increment of it, else NaN
// (unknown). Finite readings outside [range_min, range_max] become NaN; -inf becomes 0 (blocked
// at the sensor); NaN and +inf pass through. `sensor_offset`: yaw of the laser frame relative to
// the frame whose heading the builder is given [rad] (0 when they coincide).
void resample_scan(const ScanData& s, const pas::LaserParams& out_params, double sensor_offset,
                   float* out);

// The stack of the last num_frames observation grids O_t, oldest first, each centred on the
// robot position of its own time, padded with the first frame after reset().
class ObservationStack {
 public:
  ObservationStack(const pas::GridParams& grid, const pas::LaserParams& laser, int num_frames);

  void reset();  // new episode: the next frame fills the whole stack
  // Builds O_t from resampled ranges (builder layout), the robot position and laser heading in
  // the map frame, and person disks in the map frame; pushes it.
  void push(const pas::Vec2& robot, double laser_heading, const float* ranges,
            const std::vector<pas::Circle>& people);

  int num_frames() const { return frames_; }
  int rows() const { return builder_.params().size; }
  int cells_per_frame() const { return builder_.params().num_cells(); }
  bool empty() const { return count_ == 0; }
  const std::uint8_t* newest() const;            // the last frame pushed
  void copy_stack(std::uint8_t* out) const;      // frames * cells, oldest first
  const pas::GridBuilder& builder() const { return builder_; }

 private:
  pas::GridBuilder builder_;
  int frames_;
  std::vector<std::uint8_t> ring_;
  int head_ = -1;
  int count_ = 0;
};

// nav_msgs/OccupancyGrid data of one frame: free 0, unknown -1, occupied 100 (same cell order:
// row-major, row along +y).
void to_occupancy_values(const std::uint8_t* codes, int n, std::int8_t* out);

}  // namespace pas_ros
