// Scenario layouts with walls (docs/walls.md): the corridor and the corner, each built in its own
// frame, the rigid transform that puts one episode's scene into the world frame (goal at the
// origin), and the reachability map that checks a start can reach its goal.
//
// Units: metres, radians.
#pragma once

#include <cstdint>
#include <vector>

#include "pas/geometry.h"
#include "pas/rng.h"
#include "pas/walls.h"

namespace pas {

// open: the circle crossing (walls only from scenario.obstacles); corridor: a straight corridor
// the robot walks along while people walk it both ways; corner: an L junction, the robot and its
// goal in different arms, people coming round the corner.
enum class Layout : int { kOpen = 0, kCorridor = 1, kCorner = 2 };
inline constexpr const char* kLayoutNames[] = {"open", "corridor", "corner"};

// The wall layout a mix draws besides `layout` (scenario.layout_mix): the corridor's is the
// corner, the corner's the corridor. The open layout has none (itself): its circle crossing
// is drawn apart, without the layout's stream.
inline Layout other_wall_layout(Layout layout) {
  switch (layout) {
    case Layout::kCorridor: return Layout::kCorner;
    case Layout::kCorner: return Layout::kCorridor;
    case Layout::kOpen: break;
  }
  return layout;
}

// An axis-aligned rectangle of the layout frame [m], lo <= hi.
struct Area {
  Vec2 lo{0.0, 0.0};
  Vec2 hi{0.0, 0.0};
  Vec2 sample(Rng& rng) const;  // uniform inside: two uniforms, x first
};

// The dimensions of one episode's layout [m].
struct LayoutDims {
  Layout layout = Layout::kOpen;
  double corridor_width = 3.0;    // free width between the two walls
  double corridor_length = 12.0;
  double arm_width = 2.5;         // corner: free width of both arms
  double arm_length = 6.0;        // corner: length of each arm beyond the junction square
  double wall_thickness = 0.2;
};

// A layout in its own frame. Humans spawn in one of human_spawn (chosen uniformly) and walk to a
// point of the goal zone spawn_goal_zone names (-1: a zone drawn at random); on arrival they walk
// to the other zone. People keep to the right: a goal zone is the right half of the end it lies
// at, seen in the direction of travel. The route of anyone whose goal is out of sight runs
// through the waypoint (at most one): the robot's through the waypoint itself, a human's
// through a point of its own drawn with its goal in the via area of its goal zone (the quarter
// of the junction on its right), so that two flows pass each other instead of meeting at one
// point and jamming, as ORCA crowds do.
struct LayoutPlan {
  std::vector<Polygon> walls;         // counter-clockwise
  Area robot_start, robot_goal;
  std::vector<Area> human_spawn;
  std::vector<int> spawn_goal_zone;   // one per spawn area
  std::vector<Area> human_goal;       // the goal zones
  std::vector<Vec2> waypoints;        // corner: the junction's centre
  std::vector<Area> via_area;         // one per goal zone (with a waypoint)
  double waypoint_reach = 1.0;        // a waypoint counts as passed within this of it [m]
};

// The walls, areas and waypoints of `dims` (kOpen: none; the circle crossing has its own
// samplers). corridor: free space [-L/2, L/2] x [-W/2, W/2], a wall along each long side and one
// closing each end; the robot starts in x in [-L/2 + 2, -L/8], its goal lies in [L/8, L/2 - 2]
// (2 m from the ends, where people turn). corner: the junction square [0, W]^2, one arm along
// -x and one along +y, an outer and an inner L-shaped wall and an end wall closing each arm; the
// robot starts in the -x arm between 2 m from its end and a third of its length from the
// junction, its goal lies as far into the +y arm. `clearance` keeps the robot's areas that far
// from the side walls.
LayoutPlan plan_layout(const LayoutDims& dims, double clearance);

// The rigid transform of one episode: world = R(angle) * M * (p - origin), M mirrors y when
// `mirror`. Distances, and so every clearance test, are the same in both frames.
struct SceneFrame {
  Vec2 origin{0.0, 0.0};
  double angle = 0.0;
  bool mirror = false;
  Vec2 to_world(const Vec2& p) const;
  // The polygon in the world frame, still counter-clockwise (a mirror reverses the order).
  Polygon to_world(const Polygon& polygon) const;
};

// Free cells and what a seed reaches, on a grid of `cell` metres over the box [lo, hi]: a cell is
// free when the walls are at least clearance + cell / 2 from its centre, so that the straight
// move between the centres of two free 4-neighbours keeps `clearance` from every wall. At most
// 10^6 cells: a larger box takes larger cells.
class ReachMap {
 public:
  ReachMap(const Walls& walls, const Vec2& lo, const Vec2& hi, double clearance,
           double cell = 0.1);

  // Marks every free cell that the free cell of `from` reaches (adds to earlier floods);
  // false when `from` is outside the box or its cell is not free.
  bool flood(const Vec2& from);
  // Marks what the free cells inside `area` reach.
  void flood(const Area& area);
  void forget();  // clears what earlier floods reached
  bool free(const Vec2& p) const;
  bool reached(const Vec2& p) const;
  // Whether any reached cell's centre lies in the area (a box of the same frame), at least
  // min_dist from `away` and with the walls at least `clearance` from it.
  bool reaches(const Area& area, const Vec2& away = Vec2::Zero(), double min_dist = 0.0,
               double clearance = 0.0) const;
  // Whether any cell's centre in the area has the walls at least `clearance` from it.
  bool has_clear(const Area& area, double clearance) const;

 private:
  long index(const Vec2& p) const;  // -1 outside the box
  Vec2 centre(long i) const;
  bool any_in(const Area& area, const std::vector<std::uint8_t>& mask, const Vec2& away,
              double min_dist, double clearance) const;

  Vec2 lo_;
  double cell_;
  long nx_ = 0, ny_ = 0;
  std::vector<std::uint8_t> free_, reached_;
  std::vector<float> clearance_;  // per cell: the walls' signed distance from its centre [m]
};

}  // namespace pas
