// Small geometric types shared by the laser, the grids and the crowd. Units: metres, radians.
#pragma once

#include <Eigen/Core>

namespace pas {

using Vec2 = Eigen::Vector2d;

// A disk: a person seen from above, or a detection of one.
struct Circle {
  Vec2 center{0.0, 0.0};  // world frame [m]
  double radius = 0.0;    // [m], >= 0
};

// An obstacle edge from a to b (world frame [m]).
struct Segment {
  Vec2 a{0.0, 0.0};
  Vec2 b{0.0, 0.0};
};

// Closest approach of two points moving linearly over one step: relative position p0 at the
// start, p1 at the end. Returns the minimum distance over the segment between them.
double min_distance_along(const Vec2& p0, const Vec2& p1);

}  // namespace pas
