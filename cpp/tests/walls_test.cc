// Static obstacles on constructed scenes: polygon checks, the laser and the grids against walls,
// wall collisions, what obs-orca sees, and the corridor and corner layouts over many seeds
// (spawns clear of the walls, goals reachable, people inside the corridor and round the corner).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "pas/crowd.h"
#include "pas/grid.h"
#include "pas/laser.h"
#include "pas/layout.h"
#include "pas/rng.h"
#include "pas/walls.h"

using namespace pas;

namespace {

Polygon box(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

std::string refusal(const Polygon& p) {
  try {
    check_polygon(p, "obstacles[3]");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// The cell code of the newest frame at world point p (grid centred on the robot, world axes).
std::uint8_t cell_at(const std::vector<std::uint8_t>& stack, const EnvParams& p, int frames,
                     const Vec2& robot, const Vec2& point) {
  const int n = p.grid.size;
  const double res = p.grid.resolution, half = 0.5 * n * res;
  const int j = static_cast<int>(std::floor((point.x() - robot.x() + half) / res));
  const int i = static_cast<int>(std::floor((point.y() - robot.y() + half) / res));
  return stack[static_cast<std::size_t>(frames - 1) * n * n + i * n + j];
}

// The robot at the origin, a wall 1 m ahead (x in [1, 1.2]) and one human behind it.
Scene wall_scene(bool with_wall) {
  Scene s;
  s.robot_position = {0.0, 0.0};
  s.humans = {{{2.0, 0.0}, 0.3}};
  s.human_goals = {{2.0, 0.0}};  // at its goal: stands still
  if (with_wall) s.walls = {box(1.0, -1.0, 1.2, 1.0)};
  return s;
}

EnvParams one_human() {
  EnvParams p;
  p.scenario.num_humans = 1;
  return p;
}

// Brute-force ray casting against every segment for every beam: the nearest t >= 0.
std::vector<float> slow_scan(const LaserParams& lp, const Vec2& o, double heading,
                             const std::vector<Segment>& segs) {
  std::vector<float> r(lp.num_beams, std::numeric_limits<float>::infinity());
  for (int k = 0; k < lp.num_beams; ++k) {
    const double a = heading + lp.angle_min() + k * lp.angle_increment();
    const Vec2 u(std::cos(a), std::sin(a));
    for (const Segment& s : segs) {
      const Vec2 e = s.b - s.a, w = s.a - o;
      const double den = u.x() * e.y() - u.y() * e.x();
      if (std::abs(den) < 1e-15) continue;
      const double t = (w.x() * e.y() - w.y() * e.x()) / den;
      const double sp = (w.x() * u.y() - w.y() * u.x()) / den;
      if (t >= 0 && sp >= 0 && sp <= 1 && t <= lp.range_max && t < r[k]) r[k] = static_cast<float>(t);
    }
  }
  return r;
}

// A random star-shaped counter-clockwise polygon around c.
Polygon random_polygon(Rng& rng, const Vec2& c, int n) {
  Polygon p;
  for (int k = 0; k < n; ++k) {
    const double a = kTwoPi * (k + rng.uniform(0.1, 0.9)) / n;
    const double r = rng.uniform(0.3, 2.0);
    p.push_back(c + r * Vec2(std::cos(a), std::sin(a)));
  }
  return p;
}

// Whether p is in the arm of the corner layout (default dimensions, no rotation or mirror)
// whose direction from the junction centre `j` is `dir`.
bool in_arm(const Vec2& p, const Vec2& j, const Vec2& dir, double half_width) {
  return (p - j).dot(dir) > half_width;
}

}  // namespace

TEST(PolygonTest, AcceptsSimpleCounterClockwisePolygons) {
  EXPECT_EQ(refusal(box(0, 0, 1, 2)), "");
  EXPECT_EQ(refusal({{0, 0}, {4, 0}, {4, 1}, {1, 1}, {1, 4}, {0, 4}}), "");  // an L
  EXPECT_GT(twice_signed_area(box(0, 0, 1, 2)), 0.0);
}

TEST(PolygonTest, RefusalsNameThePolygonAndTheVertexOrEdges) {
  EXPECT_NE(refusal({{0, 0}, {1, 0}}).find("obstacles[3]: has 2 vertices"), std::string::npos);
  EXPECT_NE(refusal({{0, 0}, {0, 1}, {1, 1}, {1, 0}}).find("clockwise"), std::string::npos);
  const std::string bow = refusal({{0, 0}, {1, 1}, {1, 0}, {0, 1}});  // a bow tie
  EXPECT_NE(bow.find("edge 0 (vertices 0-1) and edge 2 (vertices 2-3) cross"),
            std::string::npos) << bow;
  EXPECT_NE(refusal({{0, 0}, {1, 0}, {1, 0}, {0, 1}}).find("vertex 2 repeats vertex 1"),
            std::string::npos);
  EXPECT_NE(refusal({{0, 0}, {1, 0}, {0, std::nan("")}}).find("vertex 2 is not finite"),
            std::string::npos);
  EXPECT_NE(refusal({{0, 0}, {2, 0}, {1, 0}, {1, 1}}).find("fold back"), std::string::npos);
}

TEST(WallsTest, SignedDistanceCrossingAndClearPath) {
  Walls w;
  w.assign({box(0, 0, 1, 1)});
  EXPECT_NEAR(w.signed_distance({2.0, 0.5}), 1.0, 1e-12);
  EXPECT_NEAR(w.signed_distance({0.5, 0.6}), -0.4, 1e-12);
  EXPECT_TRUE(w.crosses({-1, 0.5}, {2, 0.5}));
  EXPECT_FALSE(w.crosses({-1, 2}, {2, 2}));
  EXPECT_TRUE(w.clear_path({-1, 2}, {2, 2}, 0.9));
  EXPECT_FALSE(w.clear_path({-1, 2}, {2, 2}, 1.1));
  EXPECT_EQ(w.nearest({3, 0}), 0);
}

TEST(WallsLaserTest, ARayStopsAtAWallBeforeAPersonBehindIt) {
  Laser laser(LaserParams{});
  const Circle person{{3.0, 0.0}, 0.3};
  const Segment wall{{1.0, -1.0}, {1.0, 1.0}};
  std::vector<float> r(1440);
  std::vector<std::int16_t> ids(1440), segs(1440);
  laser.scan({0, 0}, 0.0, &person, 1, &wall, 1, r.data(), ids.data(), segs.data());
  const int ahead = 720;  // beam 720 points along +x
  EXPECT_NEAR(r[ahead], 1.0, 1e-6);
  EXPECT_EQ(ids[ahead], -1);
  EXPECT_EQ(segs[ahead], 0);
  EXPECT_TRUE(std::isinf(r[0]));  // behind the robot nothing
  EXPECT_EQ(segs[0], -1);
}

TEST(WallsLaserTest, SegmentCastingEqualsBruteForceOnRandomScenes) {
  LaserParams lp;
  lp.range_max = 12.0;
  Laser laser(lp);
  Rng rng(5);
  for (int scene = 0; scene < 50; ++scene) {
    std::vector<Segment> segs;
    for (int k = 0; k < 20; ++k)
      segs.push_back({{rng.uniform(-8, 8), rng.uniform(-8, 8)},
                      {rng.uniform(-8, 8), rng.uniform(-8, 8)}});
    const Vec2 o(rng.uniform(-2, 2), rng.uniform(-2, 2));
    const double heading = rng.uniform(-3, 3);
    std::vector<float> fast(lp.num_beams);
    laser.scan(o, heading, nullptr, 0, segs.data(), static_cast<int>(segs.size()), fast.data(),
               nullptr);
    const std::vector<float> slow = slow_scan(lp, o, heading, segs);
    for (int k = 0; k < lp.num_beams; ++k) {
      if (std::isinf(slow[k])) {
        ASSERT_TRUE(std::isinf(fast[k])) << "scene " << scene << " beam " << k;
      } else {
        // The segments are cast in single precision: within a millimetre even for grazing
        // beams, far below a laser's noise.
        ASSERT_NEAR(fast[k], slow[k], 1e-3) << "scene " << scene << " beam " << k;
      }
    }
  }
}

TEST(WallsGridTest, PolygonCellsAreTheCellsWithTheirCentreInside) {
  Rng rng(9);
  for (bool aligned : {false, true}) {
    GridParams gp;
    gp.heading_aligned = aligned;
    GridBuilder g(gp, LaserParams{});
    for (int scene = 0; scene < 40; ++scene) {
      const Vec2 robot(rng.uniform(-1, 1), rng.uniform(-1, 1));
      const double heading = rng.uniform(-3, 3);
      const Polygon poly = random_polygon(rng, {rng.uniform(-5, 5), rng.uniform(-5, 5)}, 7);
      std::vector<std::uint8_t> out(gp.num_cells(), kFree);
      g.paint_polygon(robot, heading, poly, kOccupied, out.data());
      const double c = std::cos(heading), s = std::sin(heading);
      int mismatches = 0;
      for (int i = 0; i < gp.size; ++i)
        for (int j = 0; j < gp.size; ++j) {
          const Vec2 q(-5.0 + 0.1 * (j + 0.5), -5.0 + 0.1 * (i + 0.5));  // grid frame
          const Vec2 w = aligned ? robot + Vec2(c * q.x() - s * q.y(), s * q.x() + c * q.y())
                                 : robot + q;
          mismatches += (out[i * gp.size + j] == kOccupied) != polygon_contains(poly, w);
        }
      EXPECT_EQ(mismatches, 0) << "scene " << scene << (aligned ? " aligned" : "");
    }
  }
}

TEST(WallsSceneTest, AHumanBehindAWallIsUnknownInObservationAndOccupiedInGroundTruth) {
  const EnvParams p = one_human();
  for (bool wall : {false, true}) {
    CrowdEnv e(p);
    e.reset(3);
    e.set_scene(wall_scene(wall));
    std::vector<std::uint8_t> obs(4 * p.grid.num_cells()), gt(p.grid.num_cells());
    e.copy_obs_stack(obs.data());
    e.copy_gt_stack(gt.data());
    const Vec2 robot = e.robot_position();
    EXPECT_EQ(cell_at(gt, p, 1, robot, {2.0, 0.0}), kOccupied);
    EXPECT_EQ(cell_at(obs, p, 4, robot, {0.5, 0.0}), kFree);
    if (wall) {
      EXPECT_EQ(e.detected()[0], 0);
      EXPECT_EQ(cell_at(obs, p, 4, robot, {2.0, 0.0}), kUnknown);   // the hidden person
      EXPECT_EQ(cell_at(obs, p, 4, robot, {1.6, 0.5}), kUnknown);   // free space behind
      EXPECT_EQ(cell_at(gt, p, 1, robot, {1.1, 0.5}), kOccupied);   // the wall in G_t
      EXPECT_EQ(cell_at(gt, p, 1, robot, {1.6, 0.5}), kFree);
      EXPECT_EQ(e.walls_seen(), std::vector<std::uint8_t>{1});
    } else {
      EXPECT_EQ(e.detected()[0], 1);
      EXPECT_EQ(cell_at(obs, p, 4, robot, {2.0, 0.0}), kOccupied);
    }
  }
}

TEST(WallsSceneTest, TheWallCellsTheLaserSeesAreOccupiedInObservation) {
  const EnvParams p = one_human();
  CrowdEnv e(p);
  e.reset(3);
  Scene s = wall_scene(true);
  s.humans = {{{-4.0, 4.0}, 0.3}};  // out of the way
  s.human_goals = {{-4.0, 4.0}};
  e.set_scene(s);
  std::vector<std::uint8_t> obs(4 * p.grid.num_cells()), gt(p.grid.num_cells());
  e.copy_obs_stack(obs.data());
  e.copy_gt_stack(gt.data());
  const Vec2 robot = e.robot_position();
  // The face of the wall towards the robot, y from -0.95 to 0.95 (within the 3 m view).
  for (double y = -0.95; y <= 0.95; y += 0.1)
    EXPECT_EQ(cell_at(obs, p, 4, robot, {1.05, y}), kOccupied) << "y = " << y;
  // Every occupied cell of O_t is a wall cell of G_t or its neighbour in front of the face.
  int occupied = 0;
  for (int c = 0; c < p.grid.num_cells(); ++c)
    occupied += obs[3 * p.grid.num_cells() + c] == kOccupied;
  EXPECT_GE(occupied, 20);
  EXPECT_LE(occupied, 40);
}

TEST(WallsSceneTest, TheRobotDrivingIntoAWallCollides) {
  EnvParams p = one_human();
  CrowdEnv e(p);
  e.reset(3);
  Scene s = wall_scene(true);
  s.humans = {{{-4.0, 4.0}, 0.3}};
  s.human_goals = {{-4.0, 4.0}};
  e.set_scene(s);
  e.reset(3);
  s.robot_position = {0.0, 0.5};  // off the goal at the origin
  e.set_scene(s);
  StepResult r;
  int steps = 0;
  for (; steps < 20 && !r.terminated; ++steps) r = e.step(2.0, 0.0);
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(r.code, kInfoCollision);
  EXPECT_TRUE(r.wall_collision);
  EXPECT_FLOAT_EQ(r.reward, static_cast<float>(p.scenario.collision_penalty));
  EXPECT_GT(e.robot_position().x() + p.scenario.robot_radius, 1.0);  // touches the wall
  EXPECT_GT(r.min_dist, 0.0f);  // no person involved
}

TEST(WallsSceneTest, AFastRobotCannotTunnelThroughAThinWall) {
  EnvParams p = one_human();
  p.scenario.robot_max_speed = 20.0;
  p.scenario.robot_max_accel = 100.0;
  CrowdEnv e(p);
  e.reset(3);
  Scene s = wall_scene(false);
  s.humans = {{{-4.0, 4.0}, 0.3}};
  s.human_goals = {{-4.0, 4.0}};
  s.walls = {box(1.0, -1.0, 1.05, 1.0)};
  s.robot_velocity = {20.0, 0.0};  // 5 m in one step: from x = 0 to x = 5
  e.set_scene(s);
  const StepResult r = e.step(20.0, 0.0);
  EXPECT_GT(e.robot_position().x(), 2.0);  // clear of the wall at the end of the step
  EXPECT_TRUE(r.terminated && r.wall_collision);
}

TEST(WallsSceneTest, ObsOrcaKnowsOnlyTheWallsTheLaserHits) {
  const EnvParams p = one_human();
  CrowdEnv e(p);
  e.reset(3);
  Scene s = wall_scene(true);
  s.humans = {{{-4.0, 4.0}, 0.3}};
  s.human_goals = {{-4.0, 4.0}};
  s.walls.push_back(box(2.0, -0.5, 2.2, 0.5));  // hidden behind the first wall
  e.set_scene(s);
  EXPECT_EQ(e.walls_seen(), (std::vector<std::uint8_t>{1, 0}));
}

TEST(WallsSceneTest, WithoutWallsTheSceneIsTheOpenOneAgain) {
  const EnvParams p = one_human();
  CrowdEnv a(p), b(p);
  a.reset(3);
  b.reset(3);
  b.set_scene(wall_scene(true));
  b.reset(3);  // a reset after a walled scene is the open episode of the seed
  EXPECT_TRUE(b.walls().empty());
  EXPECT_EQ(a.robot_position(), b.robot_position());
  for (int t = 0; t < 10; ++t) {
    const StepResult ra = a.step(0.5, 0.2), rb = b.step(0.5, 0.2);
    ASSERT_EQ(ra.reward, rb.reward);
    ASSERT_EQ(a.humans()[0].center, b.humans()[0].center);
  }
}

TEST(LayoutTest, TheOpenLayoutIgnoresTheLayoutRangesBitForBit) {
  EnvParams plain, turned;
  turned.scenario.layout_angle_max = 3.0;  // a range, but there are no walls to turn
  turned.scenario.layout_mirror = 1.0;
  CrowdEnv a(plain), b(turned);
  for (std::uint64_t seed : {0u, 7u, 1000u}) {
    a.reset(seed);
    b.reset(seed);
    ASSERT_EQ(a.robot_position(), b.robot_position());
    for (int h = 0; h < a.num_humans(); ++h) ASSERT_EQ(a.humans()[h].center, b.humans()[h].center);
  }
}

TEST(LayoutTest, SpawnsAreClearOfTheWallsAndGoalsReachableOverManySeeds) {
  for (Layout layout : {Layout::kCorridor, Layout::kCorner, Layout::kOpen}) {
    EnvParams p;
    ScenarioParams& s = p.scenario;
    s.layout = layout;
    s.corridor_width_max = 4.0;
    s.corridor_length_max = 16.0;
    s.corner_arm_width_max = 4.0;
    s.corner_arm_length_max = 7.0;
    s.layout_angle_max = kTwoPi;
    s.layout_mirror = 0.5;
    if (layout == Layout::kOpen) s.obstacles = {box(1.0, -3.0, 1.5, 3.0), box(-2.5, 1.0, -1.5, 2.0)};
    else s.obstacles = {box(-0.3, -0.3, 0.3, 0.3)};  // a pillar at the layout's origin
    CrowdEnv e(p);
    for (std::uint64_t seed = 0; seed < 100; ++seed) {
      e.reset(seed);
      const Walls& w = e.walls();
      ASSERT_FALSE(w.empty());
      const double need = s.robot_radius + s.spawn_gap - 1e-9;
      ASSERT_GE(w.signed_distance(e.robot_position()), need) << "start, seed " << seed;
      ASSERT_GE(w.signed_distance(e.goal()), need) << "goal, seed " << seed;
      for (int h = 0; h < e.num_humans(); ++h) {
        const double r = e.humans()[h].radius + s.spawn_gap - 1e-9;
        ASSERT_GE(w.signed_distance(e.humans()[h].center), r) << "human " << h << " seed " << seed;
        ASSERT_GE(w.signed_distance(e.human_goals()[h]), r) << "goal " << h << " seed " << seed;
      }
      // The goal reaches the start at the robot's radius (a flood fill of the walls' box).
      Vec2 lo = e.robot_position().cwiseMin(e.goal()), hi = e.robot_position().cwiseMax(e.goal());
      for (const Polygon& poly : w.polygons())
        for (const Vec2& v : poly) {
          lo = lo.cwiseMin(v);
          hi = hi.cwiseMax(v);
        }
      ReachMap reach(w, lo - Vec2(1, 1), hi + Vec2(1, 1), s.robot_radius);
      ASSERT_TRUE(reach.flood(e.goal())) << "seed " << seed;
      ASSERT_TRUE(reach.reached(e.robot_position())) << "seed " << seed;
    }
  }
}

TEST(LayoutTest, HumansInTheCorridorStayInsideIt) {
  EnvParams p;
  p.scenario.layout = Layout::kCorridor;
  p.scenario.robot_visible = 1.0;  // people go round the robot standing in their way
  p.scenario.max_steps = 400;
  CrowdEnv e(p);
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    e.reset(seed);
    std::vector<Vec2> before(e.humans().size());
    for (int t = 0; t < 400; ++t) {
      for (int h = 0; h < e.num_humans(); ++h) before[h] = e.humans()[h].center;
      const StepResult r = e.step(0.0, 0.0);
      if (r.terminated || r.truncated) break;
      for (int h = 0; h < e.num_humans(); ++h) {
        const Vec2& c = e.humans()[h].center;
        ASSERT_FALSE(e.walls().crosses(before[h], c)) << "seed " << seed << " t " << t;
        ASSERT_GT(e.walls().signed_distance(c), 0.5 * e.humans()[h].radius)
            << "seed " << seed << " t " << t;
      }
    }
  }
}

TEST(LayoutTest, TheCornersHumansComeRoundIt) {
  EnvParams p;
  p.scenario.layout = Layout::kCorner;
  p.scenario.num_humans = 2;
  p.scenario.robot_visible = 1.0;
  p.scenario.max_steps = 300;
  CrowdEnv e(p);
  const double half = 0.5 * p.scenario.corner_arm_width;
  int rounded = 0, humans = 0;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    e.reset(seed);
    // No rotation, no mirror: the arms run along -x and +y from the junction centre; people
    // spawned in the junction square itself are not counted.
    const Vec2 j = e.waypoints().at(0);
    std::vector<int> start_arm(e.num_humans(), 0), reached(e.num_humans(), 0);
    for (int h = 0; h < e.num_humans(); ++h) {
      const Vec2 c0 = e.humans()[h].center;
      start_arm[h] = in_arm(c0, j, {-1, 0}, half) ? 1 : (in_arm(c0, j, {0, 1}, half) ? 2 : 0);
      humans += start_arm[h] != 0;
    }
    for (int t = 0; t < 300; ++t) {
      const StepResult r = e.step(0.0, 0.0);
      for (int h = 0; h < e.num_humans(); ++h) {
        const Vec2& c = e.humans()[h].center;
        if ((start_arm[h] == 1 && in_arm(c, j, {0, 1}, half)) ||
            (start_arm[h] == 2 && in_arm(c, j, {-1, 0}, half)))
          reached[h] = 1;
      }
      if (r.terminated || r.truncated) break;
    }
    for (int h = 0; h < e.num_humans(); ++h) rounded += start_arm[h] != 0 && reached[h];
  }
  ASSERT_GT(humans, 20);
  EXPECT_GE(rounded, humans * 8 / 10) << rounded << " of " << humans << " came round";
}

TEST(LayoutTest, TheChecksRefuseUnplayableScenesNamingTheObstacle) {
  const auto message = [](const EnvParams& p) -> std::string {
    try {
      p.validate();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EnvParams p;
  p.scenario.obstacles = {box(-0.2, -0.2, 0.2, 0.2)};  // on the goal
  EXPECT_NE(message(p).find("scenario.obstacles[0] of layout 'open': the robot's goal (0, 0)"),
            std::string::npos) << message(p);
  // A closed ring round the goal: each wall alone would let the robot through.
  p.scenario.obstacles = {box(-3, -3, 3, -2.5), box(2.5, -2.5, 3, 2.5), box(-3, 2.5, 3, 3),
                          box(-3, -2.5, -2.5, 2.5)};
  EXPECT_NE(message(p).find("scenario.obstacles[0], [1], [2], [3] of layout 'open': no robot "
                            "start"), std::string::npos) << message(p);
  EnvParams c;
  c.scenario.layout = Layout::kCorridor;
  c.scenario.obstacles = {box(-1.0, -2.0, -0.8, 2.0)};  // across the corridor
  EXPECT_NE(message(c).find("scenario.obstacles[0] of layout 'corridor': the robot's start area "
                            "is cut off"), std::string::npos) << message(c);
  c.scenario.obstacles = {{{0, 0}, {0, 1}, {1, 1}}};
  EXPECT_NE(message(c).find("scenario.obstacles[0] of layout 'corridor': the vertices run "
                            "clockwise"), std::string::npos) << message(c);
  c.scenario.obstacles.clear();
  c.scenario.corridor_width = 1.0;
  EXPECT_NE(message(c).find("scenario.corridor_width must be > 2"), std::string::npos);
  c.scenario.corridor_width = 3.0;
  c.grid_source = GridSource::kAnalytic;
  EXPECT_NE(message(c).find("need grid_source 'scan'"), std::string::npos);
}
