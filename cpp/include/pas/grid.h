// Occupancy grids centred on the robot (SPEC section 3).
//
// Layout: size x size cells of `resolution` metres, row-major, row index = y, column index = x,
// both increasing with the world axes (or with the robot axes when heading_aligned). Cell (i, j)
// has its centre at  center + (-L/2 + res/2 + j*res, -L/2 + res/2 + i*res),  L = size * res.
//
// Cell codes are twice the paper's value so that one byte holds them exactly:
//   kFree = 0 (value 0), kUnknown = 1 (value 0.5), kOccupied = 2 (value 1).
#pragma once

#include <cstdint>
#include <vector>

#include "pas/common.h"
#include "pas/geometry.h"
#include "pas/laser.h"
#include "pas/walls.h"

namespace pas {

enum CellCode : std::uint8_t { kFree = 0, kUnknown = 1, kOccupied = 2 };

struct GridParams {
  int size = 100;             // cells per side, in [8, 1024]
  double resolution = 0.1;    // cell edge [m], > 0
  double fov_radius = 3.0;    // cells at or beyond this distance from the robot are unknown [m]
  bool heading_aligned = false;  // false: world axes (paper); true: robot axes
  void validate() const;      // throws std::invalid_argument naming the parameter
  int num_cells() const { return size * size; }

  // The parameter table (see LaserParams::for_each_field).
  template <typename Self, typename F>
  static void for_each_field(Self& self, F&& f) {
    f("size", self.size, ParamRule::in(8, 1024));
    f("resolution", self.resolution, ParamRule::above(0.0));
    f("fov_radius", self.fov_radius, ParamRule::at_least(0.0));
    f("heading_aligned", self.heading_aligned, ParamRule::any());
  }
};

// Builds ground-truth and observation grids. Not thread-safe (it caches the beam of every cell
// for the last heading); use one builder per thread.
class GridBuilder {
 public:
  GridBuilder(const GridParams& grid, const LaserParams& laser);

  const GridParams& params() const { return grid_; }
  const LaserParams& laser_params() const { return laser_; }

  // G_t: every cell whose centre lies strictly inside a disk is occupied, all others free.
  void ground_truth(const Vec2& center, double heading, const Circle* disks, int num_disks,
                    std::uint8_t* out) const;

  // O_t from a scan (REP-117: NaN = unknown, +inf = no return up to range_max, readings outside
  // [range_min, range_max] discarded) plus detected people: a cell within fov_radius is free when
  // it is nearer than the range of its beam (the beam whose sector holds the cell centre); every
  // detection is painted whole (even beyond fov_radius); all else is unknown.
  // `heading` is the sensor's x axis in the world frame.
  void observation_from_scan(const Vec2& center, double heading, const float* ranges,
                             const Circle* detections, int num_detections,
                             std::uint8_t* out) const;

  // O_t by exact analytic shadows: a cell within fov_radius (and the laser's angular field of
  // view) is free when the segment from the robot to its centre passes no disk; a person is
  // detected when some cell centre inside its disk, within fov_radius and the field of view,
  // is reached by such a segment that passes no other disk. detected (optional): one flag per
  // disk.
  void observation_analytic(const Vec2& center, double heading, const Circle* disks,
                            int num_disks, std::uint8_t* out, std::uint8_t* detected) const;

  // Marks cells strictly inside `disk` with `code` (grid centred at `center`).
  void paint_disk(const Vec2& center, double heading, const Circle& disk, std::uint8_t code,
                  std::uint8_t* out) const;

  // Marks the cells whose centre lies inside `polygon` (world frame; any orientation, edges
  // that do not cross) with `code`: the static occupancy of G_t.
  void paint_polygon(const Vec2& center, double heading, const Polygon& polygon,
                     std::uint8_t code, std::uint8_t* out) const;

  // Marks with `code` the cell that holds the end point of every beam with a static return
  // within [range_min, range_max] and nearer than fov_radius (the point 1 mm behind the surface
  // the beam hit, so that a return on a cell border falls into the obstacle): the static
  // obstacles the laser sees in O_t. `heading` is the sensor's x axis in the world frame;
  // static_ids: num_beams values, >= 0 where the return is from a static obstacle (the laser's
  // segment ids), -1 elsewhere.
  void paint_returns(const Vec2& center, double heading, const float* ranges,
                     const std::int16_t* static_ids, std::uint8_t code, std::uint8_t* out) const;

 private:
  struct FovCell {
    std::int32_t index;  // row-major cell index
    double x, y;         // centre offset from the robot in the grid frame [m]
    double dist;         // |(x, y)| [m]
  };

  // Offset of a world point in the grid frame.
  Vec2 to_grid_frame(const Vec2& center, double heading, const Vec2& p) const;
  void update_beams(double heading) const;

  GridParams grid_;
  LaserParams laser_;
  std::vector<float> beam_cos_, beam_sin_;  // beam directions in the sensor frame
  std::vector<FovCell> fov_cells_;
  mutable std::vector<std::int32_t> beam_of_cell_;  // per fov cell, -1 outside the field of view
  struct CellRef {
    std::int32_t index;
    float dist;
  };
  // For the last heading: fov cells grouped by beam (CSR) and the grid with every fov cell
  // inside the angular field of view free.
  mutable std::vector<std::int32_t> beam_start_;
  mutable std::vector<CellRef> cells_by_beam_;
  mutable std::vector<std::uint8_t> free_template_;
  mutable std::vector<std::uint8_t> done_;  // per beam: sees its whole sector (scratch)
  mutable double cached_heading_;
  mutable bool cache_valid_ = false;
  // Scratch of paint_polygon: the edges of the polygon being painted, lowest end first.
  struct EdgeSpan {
    double y_lo, y_hi, x_lo, slope;  // grid frame [m]; slope = dx/dy
  };
  mutable std::vector<EdgeSpan> edges_;
};

}  // namespace pas
