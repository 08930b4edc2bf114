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

// Which of the resampled beams (builder layout) are static returns, as the simulator's laser
// segment ids say of its own beams: out[k] = 0 when beam k has a finite reading > 0 whose end
// point lies outside every person disk grown by `margin`, else -1 (no return, or a person's).
// The simulator knows which surface a beam hit; the robot only has the detections, so a return
// within person_radius + margin of a detection is that person's (margin for the detector's
// position error and a body wider than person_radius), and every other return is static: a wall,
// furniture, or a person the detector missed. A reading of 0 (-inf in REP-117: something nearer
// than range_min) is none: it says something is there, not where. `laser` is the sensor's position
// in the people's frame, `laser_heading` the yaw there of the frame the resampled beams are in
// (the one ObservationStack::push is given); `layout` the builder's beams. Which returns
// are near enough to be painted is GridBuilder::paint_returns' rule (fov_radius, range_max).
void static_returns(const pas::LaserParams& layout, const pas::Vec2& laser, double laser_heading,
                    const float* ranges, const std::vector<pas::Circle>& people, double margin,
                    std::int16_t* out);

// The stack of the last num_frames observation grids O_t, oldest first, each centred on the
// robot position of its own time, padded with the first frame after reset(). As in the core env
// (CrowdEnv::observe), each frame is painted once, at its own time, and kept as painted: with a
// heading-aligned grid (GridParams::heading_aligned) frame k lies in the robot's axes of its own
// time, and a turn since then is not undone in the older frames (nor are they re-rendered).
class ObservationStack {
 public:
  ObservationStack(const pas::GridParams& grid, const pas::LaserParams& laser, int num_frames);

  void reset();  // new episode: the next frame fills the whole stack
  // Builds O_t from resampled ranges (builder layout), the robot position and `heading` in the
  // map frame, and person disks in the map frame; pushes it. `heading`: the yaw of the frame the
  // ranges' beams are in (GridBuilder's sensor axis), which is also the grid's x axis when it is
  // heading-aligned: the laser's for a map-aligned grid, base_link's for a heading-aligned one
  // (the scan resampled by the laser's mounting yaw, resample_scan). static_ids (optional, one
  // per builder beam, static_returns()): the beams >= 0 paint their end points occupied, as the
  // core env paints its laser's wall returns (GridBuilder::paint_returns after
  // observation_from_scan, CrowdEnv::observe_walls).
  void push(const pas::Vec2& robot, double heading, const float* ranges,
            const std::vector<pas::Circle>& people, const std::int16_t* static_ids = nullptr);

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
