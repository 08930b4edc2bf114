// Static obstacles (walls, pillars): simple counter-clockwise polygons in the world frame, the
// geometry the crowd, the laser, the grids and the collision test share.
//
// Units: metres. A polygon's inside is solid (RVO2's convention for an obstacle the agents stay
// out of); its vertices run counter-clockwise and its edges do not cross.
#pragma once

#include <string>
#include <vector>

#include "pas/geometry.h"

namespace pas {

// Vertices [m], counter-clockwise, at least 3, simple (no two edges cross or touch but
// neighbours at their shared vertex).
using Polygon = std::vector<Vec2>;

// Twice the signed area [m^2]: positive for counter-clockwise vertices.
double twice_signed_area(const Polygon& polygon);

// Throws std::invalid_argument("<name>: ...") naming the vertex or the edges at fault unless
// `polygon` has >= 3 finite vertices, no vertex equal to the next one, no two edges that cross
// or touch (other than neighbours at their shared vertex, which must not fold back), and runs
// counter-clockwise.
void check_polygon(const Polygon& polygon, const std::string& name);

// Whether p is inside the polygon (crossing number; a point on an edge may go either way).
bool polygon_contains(const Polygon& polygon, const Vec2& p);

// Distance from p to the segment a-b [m].
double point_segment_distance(const Vec2& p, const Vec2& a, const Vec2& b);

// Distance between the segments p0-p1 and a-b [m] (0 when they cross or touch).
double segment_segment_distance(const Vec2& p0, const Vec2& p1, const Vec2& a, const Vec2& b);

// The walls of one episode: their polygons and every edge as one flat list (for the laser).
class Walls {
 public:
  Walls() = default;

  // Replaces the walls (no checks: callers pass polygons that check_polygon accepted).
  void assign(const std::vector<Polygon>& polygons);
  void clear();

  bool empty() const { return polygons_.empty(); }
  const std::vector<Polygon>& polygons() const { return polygons_; }
  const std::vector<Segment>& edges() const { return edges_; }
  // The polygon of every edge (index into polygons()).
  const std::vector<int>& edge_polygon() const { return edge_polygon_; }

  // Signed distance from p to the nearest wall surface [m]: negative inside a wall, +inf
  // without walls.
  double signed_distance(const Vec2& p) const;
  // The polygon nearest to p (-1 without walls).
  int nearest(const Vec2& p) const;
  // Whether the disk of radius r at p is clear of every wall (outside them, no edge nearer
  // than r): signed_distance(p) >= r, without computing the distance.
  bool disk_clear(const Vec2& p, double r) const;
  // Whether the straight path from a to b crosses or touches a wall edge.
  bool crosses(const Vec2& a, const Vec2& b) const;
  // Whether every point of the segment a-b is at least `clearance` from every wall (and
  // outside them).
  bool clear_path(const Vec2& a, const Vec2& b, double clearance) const;

 private:
  // Whether the box [lo - m, hi + m] of polygon k holds p (else no point of it is within m).
  bool near_box(std::size_t k, const Vec2& lo, const Vec2& hi, double m) const;

  std::vector<Polygon> polygons_;
  std::vector<Segment> edges_;
  std::vector<int> edge_polygon_;
  std::vector<std::size_t> first_edge_;  // per polygon, and one past the last polygon's edges
  std::vector<Vec2> box_lo_, box_hi_;    // per polygon: its bounding box
};

}  // namespace pas
