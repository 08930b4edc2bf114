// The members of CrowdEnv for scenes with static obstacles (docs/walls.md): the checks of the
// walls, the episode's layout, placing the robot and the humans clear of the walls, the route
// round a corner, the wall collision and the walls in the grids. Scenes without walls never
// reach this code.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "pas/crowd.h"
#include "pas/orca.h"

namespace pas {
namespace {

constexpr int kMaxTrials = 100;       // draws per human goal, as the open scenario's
constexpr int kMaxRestarts = 1000;    // whole-crowd restarts
constexpr int kMaxRobotTrials = 1000; // robot goals, then starts per goal
constexpr int kMaxObstacleVertices = 10000;  // every edge must have a laser segment id
constexpr double kMaxObstacleCoordinate = 1e4;  // [m]: a scene of at most 20 km
constexpr double kReachMargin = 1.0;  // the reachability map extends this beyond the scene [m]

const char* layout_name(Layout l) { return kLayoutNames[static_cast<int>(l)]; }

double in_range(double lo, double hi, double u) { return hi >= 0.0 ? lo + u * (hi - lo) : lo; }

// The dimensions of `layout` at the lower (u = 0) or upper (u = 1) ends of their ranges.
LayoutDims dims_at(const ScenarioParams& s, Layout layout, double u) {
  LayoutDims d;
  d.layout = layout;
  d.corridor_width = in_range(s.corridor_width, s.corridor_width_max, u);
  d.corridor_length = in_range(s.corridor_length, s.corridor_length_max, u);
  d.arm_width = in_range(s.corner_arm_width, s.corner_arm_width_max, u);
  d.arm_length = in_range(s.corner_arm_length, s.corner_arm_length_max, u);
  d.wall_thickness = s.wall_thickness;
  return d;
}

// The open layout's robot start area: the square of the circle crossing.
Area open_start(const ScenarioParams& s) {
  return {{-s.start_half_width, -s.start_half_width}, {s.start_half_width, s.start_half_width}};
}

// The layouts episodes draw as a message names them: layout 'corridor', or layouts 'corridor'
// and 'corner' (a mix).
std::string layouts_name(const ScenarioParams& s) {
  const std::vector<Layout> drawn = s.drawn_layouts();
  std::string out = drawn.size() > 1 ? "layouts" : "layout";
  for (std::size_t k = 0; k < drawn.size(); ++k)
    out += (k ? " and '" : " '") + std::string(layout_name(drawn[k])) + "'";
  return out;
}

// A reachability map at the robot's radius over the plan's robot areas and every wall.
std::unique_ptr<ReachMap> reach_map(const ScenarioParams& s, Layout layout, const LayoutPlan& plan,
                                    const Walls& walls) {
  const Area start = layout == Layout::kOpen ? open_start(s) : plan.robot_start;
  Vec2 lo = start.lo.cwiseMin(plan.robot_goal.lo), hi = start.hi.cwiseMax(plan.robot_goal.hi);
  for (const Polygon& poly : walls.polygons())
    for (const Vec2& v : poly) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  const Vec2 margin(kReachMargin, kReachMargin);
  return std::make_unique<ReachMap>(walls, lo - margin, hi + margin, s.robot_radius);
}

// What the scene check of one set of dimensions finds wrong ("" when nothing), with the walls
// of the plan and the obstacles but `skip` (-1: none).
std::string scene_problem(const ScenarioParams& s, const LayoutDims& dims, int skip) {
  LayoutPlan plan = plan_layout(dims, s.robot_radius + s.spawn_gap);
  for (std::size_t k = 0; k < s.obstacles.size(); ++k)
    if (static_cast<int>(k) != skip) plan.walls.push_back(s.obstacles[k]);
  Walls walls;
  walls.assign(plan.walls);
  const auto reach = reach_map(s, dims.layout, plan, walls);
  // Starts and goals keep robot_radius + spawn_gap from the walls, paths robot_radius.
  const double clear = s.robot_radius + s.spawn_gap;
  if (dims.layout == Layout::kOpen) {
    if (walls.signed_distance(Vec2::Zero()) < clear)
      return "the robot's goal (0, 0) is inside a wall or nearer to one than robot_radius + "
             "spawn_gap";
    reach->flood(Vec2::Zero());
    if (!reach->reaches(open_start(s), Vec2::Zero(), s.min_start_goal_dist, clear))
      return "no robot start in the start square at min_start_goal_dist or more can reach the "
             "goal (0, 0) at the robot's radius";
    return "";
  }
  if (!reach->has_clear(plan.robot_goal, clear))
    return "the robot's goal area is covered: no point of it is robot_radius + spawn_gap clear";
  if (!reach->has_clear(plan.robot_start, clear))
    return "the robot's start area is covered: no point of it is robot_radius + spawn_gap clear";
  reach->flood(plan.robot_goal);
  if (!reach->reaches(plan.robot_start, Vec2::Zero(), 0.0, clear))
    return "the robot's start area is cut off from its goal area at the robot's radius";
  return "";
}

// Throws naming the obstacle at fault when the scene of `dims` is not playable.
void check_scene(const ScenarioParams& s, const LayoutDims& dims) {
  const std::string problem = scene_problem(s, dims, -1);
  if (problem.empty()) return;
  const std::string where = std::string(" of layout '") + layout_name(dims.layout) + "'";
  // The obstacles at fault: each one whose removal alone makes the scene playable.
  std::string names;
  for (std::size_t k = 0; k < s.obstacles.size(); ++k)
    if (scene_problem(s, dims, static_cast<int>(k)).empty())
      names += (names.empty() ? "scenario.obstacles[" : ", [") + std::to_string(k) + "]";
  if (names.empty()) names = "scenario.obstacles, all of them together,";
  throw std::invalid_argument(names + where + ": " + problem);
}

}  // namespace

void ScenarioParams::validate_walls() const {
  const struct {
    double lo, hi;
    const char* name;
  } ranges[] = {{corridor_width, corridor_width_max, "scenario.corridor_width_max"},
                {corridor_length, corridor_length_max, "scenario.corridor_length_max"},
                {corner_arm_width, corner_arm_width_max, "scenario.corner_arm_width_max"},
                {corner_arm_length, corner_arm_length_max, "scenario.corner_arm_length_max"},
                {layout_angle, layout_angle_max, "scenario.layout_angle_max"}};
  for (const auto& r : ranges)
    require(r.hi == -1.0 || r.hi >= r.lo, r.name, "-1 (fixed) or >= the range's lower end", r.hi);
  // The open layout's circle crossing has no layout stream to draw from, nor an other layout.
  require(layout_mix == 0.0 || layout != Layout::kOpen, "scenario.layout_mix",
          "0 with layout 'open' (a mix draws between the wall layouts corridor and corner)",
          layout_mix);
  const std::vector<Layout> drawn = drawn_layouts();
  const auto drawn_has = [&drawn](Layout l) {
    return std::find(drawn.begin(), drawn.end(), l) != drawn.end();
  };
  // Room for the robot and the widest human across the narrowest corridor or arm.
  const double body = 2.0 * (std::max(robot_radius, human_radius_max) + spawn_gap);
  if (drawn_has(Layout::kCorridor))
    require(corridor_width > body, "scenario.corridor_width",
            "> 2 (max(robot_radius, human_radius_max) + spawn_gap)", corridor_width);
  if (drawn_has(Layout::kCorner))
    require(corner_arm_width > body, "scenario.corner_arm_width",
            "> 2 (max(robot_radius, human_radius_max) + spawn_gap)", corner_arm_width);
  std::size_t vertices = 0;
  for (std::size_t k = 0; k < obstacles.size(); ++k) {
    const std::string name = "scenario.obstacles[" + std::to_string(k) + "] of " +
                             layouts_name(*this);
    check_polygon(obstacles[k], name);
    for (std::size_t i = 0; i < obstacles[k].size(); ++i)
      if (obstacles[k][i].cwiseAbs().maxCoeff() > kMaxObstacleCoordinate)
        throw std::invalid_argument(name + ": vertex " + std::to_string(i) +
                                    " is more than 10 km from the origin");
    vertices += obstacles[k].size();
  }
  require(vertices <= kMaxObstacleVertices, "scenario.obstacles: vertices in all",
          "<= 10000", static_cast<double>(vertices));
  if (obstacles.empty()) return;
  // Every layout an episode can draw, at both ends of its ranges.
  for (const Layout l : drawn) {
    check_scene(*this, dims_at(*this, l, 0.0));
    check_scene(*this, dims_at(*this, l, 1.0));
  }
}

std::vector<Layout> ScenarioParams::drawn_layouts() const {
  if (layout_mix <= 0.0) return {layout};
  if (layout_mix >= 1.0) return {other_wall_layout(layout)};
  return {layout, other_wall_layout(layout)};
}

void CrowdEnv::draw_layout(std::uint64_t seed) {
  const ScenarioParams& s = params_.scenario;
  // Seven uniforms in a fixed order from a stream of their own (three jumps of the seed's
  // generator), whichever ranges are set: the two corridor, the two corner dimensions, the
  // angle, the mirror, then the layout of a mix. The layout's comes last so that the six
  // before it are those of before; both layouts' dimensions are drawn whichever is chosen, so
  // an episode of a mix is the episode of its layout's own config with the same seed.
  Rng stream(seed);
  for (int k = 0; k < 3; ++k) stream.jump();
  double u[7];
  for (double& v : u) v = stream.uniform();
  dims_ = dims_at(s, s.episode_layout(u[6]), 0.0);
  dims_.corridor_width = in_range(s.corridor_width, s.corridor_width_max, u[0]);
  dims_.corridor_length = in_range(s.corridor_length, s.corridor_length_max, u[1]);
  dims_.arm_width = in_range(s.corner_arm_width, s.corner_arm_width_max, u[2]);
  dims_.arm_length = in_range(s.corner_arm_length, s.corner_arm_length_max, u[3]);
  frame_ = SceneFrame{};
  frame_.angle = in_range(s.layout_angle, s.layout_angle_max, u[4]);
  frame_.mirror = u[5] < s.layout_mirror;
}

void CrowdEnv::place_scene() {
  const ScenarioParams& s = params_.scenario;
  plan_ = plan_layout(dims_, s.robot_radius + s.spawn_gap);
  for (const Polygon& poly : s.obstacles) plan_.walls.push_back(poly);
  // Everything is placed in the layout's frame (walls_ holds its walls meanwhile), then the
  // whole scene moves into the world frame with the goal at the origin.
  walls_.assign(plan_.walls);
  waypoints_.clear();
  std::unique_ptr<ReachMap> reach;
  if (!s.obstacles.empty()) reach = reach_map(s, dims_.layout, plan_, walls_);
  std::fill(human_zone_.begin(), human_zone_.end(), -1);
  if (dims_.layout == Layout::kOpen) {
    place_open_robot(reach.get());
    spawn_humans();
  } else {
    place_layout_robot(reach.get());
    frame_.origin = goal_;
    place_layout_humans();
  }
  robot_pos_ = frame_.to_world(robot_pos_);
  goal_ = Vec2::Zero();
  for (int h = 0; h < num_humans(); ++h) {
    humans_[h].center = frame_.to_world(humans_[h].center);
    human_goal_[h] = frame_.to_world(human_goal_[h]);
    human_route_[h] = 0;
    if (!plan_.waypoints.empty()) human_via_[h] = human_via_point(human_zone_[h]);
  }
  std::vector<Polygon> world;
  for (const Polygon& poly : plan_.walls) world.push_back(frame_.to_world(poly));
  use_walls(world);
  for (const Vec2& w : plan_.waypoints) waypoints_.push_back(frame_.to_world(w));
  waypoint_reach_ = plan_.waypoint_reach;
  robot_route_ = 0;
}

void CrowdEnv::place_open_robot(ReachMap* reach) {
  const ScenarioParams& s = params_.scenario;
  // The circle crossing's start square, clear of the walls and (with obstacles of the user's)
  // connected to the goal; validate() checked that such starts exist.
  if (reach) reach->flood(goal_);
  for (int trial = 0; trial < 1000000; ++trial) {
    robot_pos_ = Vec2(rng_.uniform(-s.start_half_width, s.start_half_width),
                      rng_.uniform(-s.start_half_width, s.start_half_width));
    if ((robot_pos_ - goal_).norm() >= s.min_start_goal_dist &&
        clear_of_walls(robot_pos_, s.robot_radius) && (!reach || reach->reached(robot_pos_)))
      return;
  }
  throw std::runtime_error("could not place the robot's start clear of scenario.obstacles");
}

void CrowdEnv::place_layout_robot(ReachMap* reach) {
  const ScenarioParams& s = params_.scenario;
  for (int g = 0; g < kMaxRobotTrials; ++g) {
    goal_ = plan_.robot_goal.sample(rng_);
    if (!clear_of_walls(goal_, s.robot_radius)) continue;
    if (reach) {
      reach->forget();
      if (!reach->flood(goal_)) continue;
    }
    for (int t = 0; t < kMaxRobotTrials; ++t) {
      robot_pos_ = plan_.robot_start.sample(rng_);
      if (clear_of_walls(robot_pos_, s.robot_radius) && (!reach || reach->reached(robot_pos_)))
        return;
    }
  }
  throw std::runtime_error(std::string("could not place the robot's start and goal in layout '") +
                           layout_name(dims_.layout) + "' clear of scenario.obstacles");
}

void CrowdEnv::place_layout_humans() {
  const int areas = static_cast<int>(plan_.human_spawn.size());
  for (int restart = 0; restart < kMaxRestarts; ++restart) {
    bool placed_all = true;
    for (int h = 0; h < num_humans() && placed_all; ++h) {
      draw_body(h);
      int area = -1;
      for (int trial = 0; trial < kMaxTrials && area < 0; ++trial) {
        const int a = std::min(areas - 1, static_cast<int>(rng_.uniform() * areas));
        const Vec2 p = plan_.human_spawn[a].sample(rng_);
        if (clear_of_others(h, p, humans_[h].radius)) {
          humans_[h].center = p;
          area = a;
        }
      }
      if (area < 0) {
        placed_all = false;
        break;
      }
      int zone = plan_.spawn_goal_zone[area];
      if (zone < 0) zone = rng_.uniform() < 0.5 ? 0 : 1;
      placed_all = layout_goal(h, zone, h, false, human_goal_[h]);
      human_zone_[h] = zone;
      human_vel_[h] = Vec2::Zero();
    }
    if (placed_all) return;
  }
  throw std::runtime_error("could not place " + std::to_string(num_humans()) +
                           " humans in layout '" + layout_name(dims_.layout) +
                           "'; lower scenario.num_humans or widen the layout");
}

bool CrowdEnv::layout_goal(int h, int zone, int others, bool world, Vec2& goal) {
  const ScenarioParams& s = params_.scenario;
  const double r = humans_[h].radius;
  bool found = false;
  for (int trial = 0; trial < kMaxTrials; ++trial) {
    Vec2 g = plan_.human_goal[zone].sample(rng_);
    if (world) g = frame_.to_world(g);
    bool ok = (g - robot_pos_).norm() >= r + s.robot_radius + s.spawn_gap &&
              (g - goal_).norm() >= r + s.robot_radius + s.spawn_gap;
    for (int j = 0; j < others && ok; ++j) {
      if (j == h) continue;
      const double d = r + humans_[j].radius + s.spawn_gap;
      ok = (g - humans_[j].center).norm() >= d && (g - human_goal_[j]).norm() >= d;
    }
    // The first draw clear of the walls is kept unless a later one is clear of everyone too
    // (as the open scenario keeps its last draw); the walls are the dearest test.
    if ((ok || !found) && clear_of_walls(g, r)) {
      goal = g;
      found = true;
      if (ok) break;
    }
  }
  return found;
}

void CrowdEnv::use_walls(const std::vector<Polygon>& world_walls) {
  walls_.assign(world_walls);
  crowd_->clear_obstacles();
  std::vector<orca::Vector2<double>> vertices;
  for (const Polygon& poly : world_walls) {
    vertices.clear();
    for (const Vec2& v : poly) vertices.push_back({v.x(), v.y()});
    crowd_->add_obstacle(vertices);
  }
  if (!world_walls.empty()) crowd_->process_obstacles();
}

bool CrowdEnv::clear_of_walls(const Vec2& p, double r) const {
  return walls_.empty() || walls_.disk_clear(p, r + params_.scenario.spawn_gap);
}

Vec2 CrowdEnv::route_target(const Vec2& p, const Vec2& goal, const Vec2& via, double clearance,
                            int& passed) const {
  if (!passed && ((p - via).norm() < waypoint_reach_ || walls_.clear_path(p, goal, clearance)))
    passed = 1;  // at the waypoint, or the goal is in plain sight: no detour
  return passed ? goal : via;
}

Vec2 CrowdEnv::human_via_point(int zone) {
  return frame_.to_world(plan_.via_area[zone].sample(rng_));
}

bool CrowdEnv::hits_wall(const Vec2& from, const Vec2& to) const {
  // The disk at the end of the step, or a centre that passed through a wall on the way (a fast
  // robot must not tunnel through a thin wall between two steps).
  return !walls_.disk_clear(to, params_.scenario.robot_radius) || walls_.crosses(from, to);
}

void CrowdEnv::select_front_edges() {
  const std::vector<Segment>& edges = walls_.edges();
  const std::vector<int>& polygon_of = walls_.edge_polygon();
  const Vec2& p = robot_pos_;
  front_edges_.clear();
  front_ids_.clear();
  int inside = -1;  // the polygon holding the robot, if any
  for (std::size_t k = 0; k < walls_.polygons().size() && inside < 0; ++k)
    if (polygon_contains(walls_.polygons()[k], p)) inside = static_cast<int>(k);
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const Vec2 d = edges[e].b - edges[e].a, q = p - edges[e].a;
    // Counter-clockwise: the outer side of an edge is on its right.
    if (d.x() * q.y() - d.y() * q.x() < 0.0 || polygon_of[e] == inside) {
      front_edges_.push_back(edges[e]);
      front_ids_.push_back(static_cast<int>(e));
    }
  }
}

void CrowdEnv::observe_walls(std::uint8_t* obs, std::uint8_t* gt) {
  grids_.paint_returns(robot_pos_, robot_theta_, ranges_.data(), segment_ids_.data(), kOccupied,
                       obs);
  for (const Polygon& poly : walls_.polygons())
    grids_.paint_polygon(robot_pos_, robot_theta_, poly, kOccupied, gt);
}

std::vector<std::uint8_t> CrowdEnv::walls_seen() const {
  std::vector<std::uint8_t> seen(walls_.polygons().size(), 0);
  if (walls_.empty()) return seen;
  for (const std::int16_t e : segment_ids_)
    if (e >= 0) seen[walls_.edge_polygon()[front_ids_[e]]] = 1;
  return seen;
}

}  // namespace pas
