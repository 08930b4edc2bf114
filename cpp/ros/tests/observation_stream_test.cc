// ObservationStream pairs a scan with the detections of its stamp: a due scan waits up to
// detections_wait for a PoseArray as new as itself (DR-SPAAM answers a scan tens of ms later),
// so the people painted into O_t are those of the scan, not of the one before (unit tests on
// constructed messages: one robot at the origin, no laser returns, one person per PoseArray);
// the scan's static returns painted or not (static_returns).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2/buffer_core.h>
#include <tf2_msgs/TFMessage.h>

#include "pas_ros/driver.h"
#include "pas_ros/observation_stream.h"

namespace pas_ros {
namespace {

constexpr double kT0 = 100.0;  // ROS time of the first inputs [s]

geometry_msgs::TransformStamped transform(const std::string& parent, const std::string& child,
                                          double stamp, double yaw = 0.0) {
  geometry_msgs::TransformStamped t;
  t.header.frame_id = parent;
  t.header.stamp = ros::Time(stamp);
  t.child_frame_id = child;
  t.transform.rotation.z = std::sin(yaw / 2);
  t.transform.rotation.w = std::cos(yaw / 2);
  return t;
}

geometry_msgs::PoseArray::ConstPtr person_at(double x, double y, double stamp) {
  geometry_msgs::PoseArray::Ptr m(new geometry_msgs::PoseArray);
  m->header.frame_id = "map";
  m->header.stamp = ros::Time(stamp);
  geometry_msgs::Pose p;
  p.position.x = x;
  p.position.y = y;
  p.orientation.w = 1.0;
  m->poses.push_back(p);
  return m;
}

sensor_msgs::LaserScan::ConstPtr empty_scan(double stamp, int beams) {
  sensor_msgs::LaserScan::Ptr s(new sensor_msgs::LaserScan);
  s->header.frame_id = "laser";
  s->header.stamp = ros::Time(stamp);
  s->angle_increment = static_cast<float>(2 * M_PI / beams);
  s->angle_min = static_cast<float>(-M_PI);
  s->angle_max = s->angle_min + s->angle_increment * (beams - 1);
  s->range_min = 0.0f;
  s->range_max = 25.0f;
  s->scan_time = 0.1f;
  s->ranges.assign(beams, std::numeric_limits<float>::infinity());  // no returns
  return s;
}

// A wall across x = 2 ahead of the robot (beams within 0.2 rad of +x) and the near side of a
// person at (0, 1) (beams within 0.25 rad of +y, 0.65 m: within person_radius + margin of them).
sensor_msgs::LaserScan::ConstPtr wall_and_person_scan(double stamp, int beams) {
  sensor_msgs::LaserScan::Ptr s(new sensor_msgs::LaserScan(*empty_scan(stamp, beams)));
  for (int k = 0; k < beams; ++k) {
    const double a = s->angle_min + k * s->angle_increment;
    if (std::abs(a) < 0.2) s->ranges[k] = static_cast<float>(2.0 / std::cos(a));
    if (std::abs(a - M_PI / 2) < 0.25) s->ranges[k] = 0.65f;
  }
  return s;
}

// How the robot stands: its heading in the map and its laser's mounting yaw on base_link [rad],
// and whether the grid turns with it.
struct Mount {
  double base_yaw = 0.0, laser_yaw = 0.0;
  bool heading_aligned = false;
};

// A stream with a goal, TF and odometry up to kT0 + 1 s; records each observation's O_t.
struct World {
  DriverParams p;
  tf2::BufferCore tf;
  std::vector<std::vector<std::uint8_t>> grids;
  std::vector<double> sent_at;
  std::vector<pas::Vec2> obs_orca;  // each observation's obs_orca_action
  std::unique_ptr<ObservationStream> stream;

  explicit World(double detections_wait, bool static_returns = true, const Mount& m = {}) {
    p.detections_wait = detections_wait;
    p.static_returns = static_returns;
    p.grid.heading_aligned = m.heading_aligned;
    ObservationStream::Hooks hooks;
    hooks.observation = [this](const ObservationStream::Observation& ob,
                               const ObservationStream::Now& now) {
      const int n = p.grid.size * p.grid.size;
      grids.emplace_back(ob.newest, ob.newest + n);
      sent_at.push_back(now.steady);
      obs_orca.emplace_back(ob.msg.obs_orca_action[0], ob.msg.obs_orca_action[1]);
    };
    stream = std::make_unique<ObservationStream>(p, tf, hooks);
    tf2_msgs::TFMessage fixed, moving;
    fixed.transforms.push_back(transform("base_link", "laser", kT0, m.laser_yaw));
    for (int k = 0; k <= 20; ++k)
      moving.transforms.push_back(transform("map", "base_link", kT0 + 0.05 * k, m.base_yaw));
    stream->on_tf(fixed, true, "test", at(0.0));
    stream->on_tf(moving, false, "test", at(0.0));
    nav_msgs::Odometry::Ptr odom(new nav_msgs::Odometry);
    odom->header.stamp = ros::Time(kT0 + 1.0);
    odom->pose.pose.orientation.w = 1.0;
    stream->on_odom(odom, at(0.0));
    geometry_msgs::PoseStamped::Ptr goal(new geometry_msgs::PoseStamped);
    goal->header.frame_id = "map";
    goal->pose.position.x = 5.0;
    goal->pose.orientation.w = 1.0;
    stream->on_goal(goal, stream->lookup(p.base_frame), at(0.0));
  }

  // The steady clock s [s] and the ROS time kT0 + s.
  static ObservationStream::Now at(double s) { return {s, ros::Time(kT0 + s)}; }
  void tick(double s) { stream->on_tick(stream->lookup(p.base_frame), at(s)); }

  // Whether O_t of observation k has a cell of `code` within 0.15 m of (x, y) (robot-centred,
  // in the grid's axes: the map's, or the robot's when heading-aligned; row along +y; the robot
  // is at the origin).
  bool code_near(std::size_t k, double x, double y, std::uint8_t code) const {
    const int n = p.grid.size;
    const double res = p.grid.resolution, half = n * res / 2;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double cx = -half + (c + 0.5) * res, cy = -half + (r + 0.5) * res;
        if (std::hypot(cx - x, cy - y) <= 0.15 && grids[k][r * n + c] == code) return true;
      }
    return false;
  }
  bool occupied_near(std::size_t k, double x, double y) const {
    return code_near(k, x, y, pas::kOccupied);
  }
};

// The old person (stamp kT0) stands at (1, 0), the scan's (stamp kT0 + 0.1) at (-1, 0).
void scan_then_late_detections(World& w, double detections_arrive) {
  w.stream->on_detections(person_at(1.0, 0.0, kT0), World::at(0.0));
  w.stream->on_scan(empty_scan(kT0 + 0.1, w.p.laser.num_beams), World::at(0.01));
  for (double s = 0.06; s < detections_arrive; s += 0.05) w.tick(s);
  if (w.grids.empty()) w.stream->on_detections(person_at(-1.0, 0.0, kT0 + 0.1),
                                               World::at(detections_arrive));
  w.tick(detections_arrive + 0.2);
}

TEST(ObservationStreamTest, ScanWaitsForTheDetectionsOfItsStamp) {
  World w(0.15);
  scan_then_late_detections(w, 0.12);  // 110 ms after the scan
  ASSERT_EQ(w.grids.size(), 1u);
  EXPECT_NEAR(w.sent_at[0], 0.12, 1e-9);  // sent when its detections came
  EXPECT_TRUE(w.occupied_near(0, -1.0, 0.0));
  EXPECT_FALSE(w.occupied_near(0, 1.0, 0.0));
}

TEST(ObservationStreamTest, ADetectorSlowerThanTheWaitGetsTheNewestDetections) {
  World w(0.15);
  scan_then_late_detections(w, 0.30);  // 290 ms: the scan leaves at the first tick past 0.15 s
  ASSERT_GE(w.grids.size(), 1u);
  EXPECT_GT(w.sent_at[0], 0.15);
  EXPECT_LT(w.sent_at[0], 0.22);
  EXPECT_TRUE(w.occupied_near(0, 1.0, 0.0));
  EXPECT_FALSE(w.occupied_near(0, -1.0, 0.0));
}

TEST(ObservationStreamTest, WithoutTheWaitTheScanLeavesAfterTheOdometryWait) {
  World w(0.0);
  scan_then_late_detections(w, 0.12);
  ASSERT_GE(w.grids.size(), 1u);
  EXPECT_LT(w.sent_at[0], 0.12);  // the first tick past kScanWait, before the detections
  EXPECT_TRUE(w.occupied_near(0, 1.0, 0.0));  // one scan late: the previous person
}

TEST(ObservationStreamTest, DetectionsBeforeTheScanSendItAtOnce) {
  World w(0.15);
  w.stream->on_detections(person_at(-1.0, 0.0, kT0 + 0.1), World::at(0.0));
  w.stream->on_scan(empty_scan(kT0 + 0.1, w.p.laser.num_beams), World::at(0.01));
  ASSERT_EQ(w.grids.size(), 1u);
  EXPECT_NEAR(w.sent_at[0], 0.01, 1e-9);
  EXPECT_TRUE(w.occupied_near(0, -1.0, 0.0));
}

// The scan's returns off every detection are static occupancy, as the core paints its walls'
// returns; static_returns false keeps people only. The person's own returns are never static.
TEST(ObservationStreamTest, StaticReturnsPaintTheWallNotThePerson) {
  World on(0.15), off(0.15, false);
  for (World* w : {&on, &off}) {
    w->stream->on_detections(person_at(0.0, 1.0, kT0 + 0.1), World::at(0.0));
    w->stream->on_scan(wall_and_person_scan(kT0 + 0.1, w->p.laser.num_beams), World::at(0.01));
    ASSERT_EQ(w->grids.size(), 1u);
    EXPECT_TRUE(w->occupied_near(0, 0.0, 1.0));
  }
  EXPECT_TRUE(on.occupied_near(0, 2.0, 0.0));
  EXPECT_TRUE(on.occupied_near(0, 2.0, 0.3));
  EXPECT_FALSE(off.occupied_near(0, 2.0, 0.0));
  // The grids differ only on the wall's face: not at the person's returns.
  const int n = on.p.grid.size;
  const double res = on.p.grid.resolution, half = n * res / 2;
  int differ = 0;
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      if (on.grids[0][r * n + c] == off.grids[0][r * n + c]) continue;
      ++differ;
      const double x = -half + (c + 0.5) * res, y = -half + (r + 0.5) * res;
      EXPECT_EQ(on.grids[0][r * n + c], pas::kOccupied);
      EXPECT_NEAR(x, 2.05, 0.06) << "cell (" << x << ", " << y << ")";
      EXPECT_LT(std::abs(y), 0.5);
    }
  EXPECT_GE(differ, 3);
}

// A heading-aligned grid lies in base_link's axes whatever the laser's mounting, a map-aligned
// one in the map's. The robot faces +y (yaw pi/2) with its laser mounted backwards (yaw pi on
// base_link): the laser's +x (the wall, 2 m) is the map's -y and the robot's -x; its +y (the
// person, at map (1, 0)) the map's +x and the robot's -y.
TEST(ObservationStreamTest, AHeadingAlignedGridIsInTheRobotsAxes) {
  World map(0.15, true, Mount{M_PI / 2, M_PI, false});
  World robot(0.15, true, Mount{M_PI / 2, M_PI, true});
  for (World* w : {&map, &robot}) {
    w->stream->on_detections(person_at(1.0, 0.0, kT0 + 0.1), World::at(0.0));
    w->stream->on_scan(wall_and_person_scan(kT0 + 0.1, w->p.laser.num_beams), World::at(0.01));
    ASSERT_EQ(w->grids.size(), 1u);
  }
  // (person, wall face, the wall's shadow, free across from it) in each grid's axes.
  EXPECT_TRUE(map.occupied_near(0, 1.0, 0.0));
  EXPECT_TRUE(map.occupied_near(0, 0.0, -2.0));
  EXPECT_TRUE(map.code_near(0, 0.0, -2.6, pas::kUnknown));
  EXPECT_FALSE(map.code_near(0, 0.0, -2.6, pas::kFree));
  EXPECT_TRUE(map.code_near(0, 0.0, 2.6, pas::kFree));
  EXPECT_TRUE(robot.occupied_near(0, 0.0, -1.0));
  EXPECT_TRUE(robot.occupied_near(0, -2.0, 0.0));
  EXPECT_TRUE(robot.code_near(0, -2.6, 0.0, pas::kUnknown));
  EXPECT_FALSE(robot.code_near(0, -2.6, 0.0, pas::kFree));
  EXPECT_TRUE(robot.code_near(0, 2.6, 0.0, pas::kFree));
  // Neither where the map-aligned grid has them, nor where the laser's axes would put them.
  EXPECT_FALSE(robot.occupied_near(0, 1.0, 0.0));
  EXPECT_FALSE(robot.occupied_near(0, 0.0, -2.0));
  EXPECT_FALSE(robot.occupied_near(0, 2.0, 0.0));
  EXPECT_FALSE(robot.occupied_near(0, 0.0, 1.0));
}

// obs-orca's action of each observation: the core's planner on the robot's state (at rest at
// the origin, heading +x: a unicycle), the goal and the people of the grid with the tracker's
// velocities; a new goal is a new episode (the first sighting stands still again).
TEST(ObservationStreamTest, EachObservationCarriesObsOrcasAction) {
  World w(0.15);
  const auto observe = [&w](double x, double stamp, double steady) {
    w.stream->on_detections(person_at(x, 0.2, stamp), World::at(steady));
    w.stream->on_scan(empty_scan(stamp, w.p.laser.num_beams), World::at(steady + 0.01));
  };
  const auto planner = [&w](double x, double vx) {
    const pas::RobotOrcaState at_rest{pas::Vec2(0, 0), pas::Vec2(0, 0), 0.0, 0.0};
    const std::vector<pas::OrcaPerson> people = {
        {pas::Circle{pas::Vec2(x, 0.2), w.p.person_radius}, pas::Vec2(vx, 0.0)}};
    const ObsOrcaParams o = w.p.obs_orca_params();
    EXPECT_EQ(o.person_radius, w.p.person_radius);
    EXPECT_EQ(o.body.time_step, w.p.time_step);
    EXPECT_EQ(o.body.kinematics, pas::Kinematics::kUnicycle);
    return pas::robot_orca_action(o.orca, o.body, at_rest,
                                  pas::Vec2(5.0, 0.0), true, people);
  };
  observe(1.5, kT0 + 0.1, 0.0);
  observe(1.4, kT0 + 0.35, 0.25);
  ASSERT_EQ(w.obs_orca.size(), 2u);
  EXPECT_EQ(w.obs_orca[0], planner(1.5, 0.0));
  EXPECT_EQ(w.obs_orca[1], planner(1.4, (1.4 - 1.5) / 0.25));
  EXPECT_NE(w.obs_orca[1], planner(1.4, 0.0));  // the person's velocity matters here
  geometry_msgs::PoseStamped::Ptr goal(new geometry_msgs::PoseStamped);
  goal->header.frame_id = "map";
  goal->pose.position.x = 5.0;
  goal->pose.orientation.w = 1.0;
  w.stream->on_goal(goal, w.stream->lookup(w.p.base_frame), World::at(0.3));
  observe(1.3, kT0 + 0.6, 0.35);
  ASSERT_EQ(w.obs_orca.size(), 3u);
  EXPECT_EQ(w.obs_orca[2], planner(1.3, 0.0));
}

// The metadata of a unicycle policy on the driver's default grid (4 x 100 x 100 at 0.1 m).
ModelGeometry unicycle_model() {
  ModelGeometry g;
  g.kinematics = "unicycle";
  g.time_step = 0.25;
  g.frames = 4;
  g.rows = g.cols = 100;
  g.resolution = 0.1;
  g.fov_radius = 3.0;
  g.num_beams = 1440;
  g.laser_fov = 2 * M_PI;
  g.range_max = 25.0;
  return g;
}

// A model that corrects obs-orca brings the values of its obs-orca; a parameter that is set must
// agree (as the geometry), and a model without a prior leaves the parameters' values.
TEST(DriverParamsTest, APriorModelBringsItsObsOrcaValues) {
  ModelGeometry g = unicycle_model();
  DriverParams plain;
  plain.model = "plain.ts";
  plain.take_model_geometry(g, {});
  EXPECT_EQ(plain.obs_orca.orca.pref_speed, ObsOrcaParams().orca.pref_speed);
  EXPECT_TRUE(plain.model_prior.empty());
  g.prior = "obs-orca";
  g.robot_orca.pref_speed = 0.4;
  g.robot_orca.max_neighbors = 5;
  g.robot_radius = 0.25;
  g.orca_radius_pad = 0.02;
  g.robot_max_speed = 0.45;
  DriverParams p;
  p.model = "prior.ts";
  try {
    p.take_model_geometry(g, {"robot_orca_max_neighbors", "robot_max_speed"});
    ADD_FAILURE() << "accepted parameters that differ from the model's obs-orca";
  } catch (const std::invalid_argument& e) {
    const std::string why = e.what();
    EXPECT_NE(why.find("robot_orca_max_neighbors 10 (driver) vs 5 (model)"), std::string::npos)
        << why;
    EXPECT_NE(why.find("robot_max_speed 0.5 (driver) vs 0.45 (model)"), std::string::npos) << why;
  }
  DriverParams q;
  q.model = "prior.ts";
  q.obs_orca.orca.pref_speed = 0.4;  // set, and the model's
  q.take_model_geometry(g, {"robot_orca_pref_speed"});
  EXPECT_EQ(q.model_prior, "obs-orca");
  EXPECT_EQ(q.obs_orca.orca.max_neighbors, 5);
  EXPECT_EQ(q.obs_orca.body.radius, 0.25);
  EXPECT_EQ(q.obs_orca.body.radius_pad, 0.02);
  EXPECT_EQ(q.obs_orca.body.max_speed, 0.45);
  EXPECT_EQ(q.obs_orca_params().body.kinematics, pas::Kinematics::kUnicycle);
}

// A heading-aligned model turns the driver's grid; grid_heading_aligned, when set, must agree.
TEST(DriverParamsTest, AHeadingAlignedModelTurnsTheGrid) {
  ModelGeometry g = unicycle_model();
  g.heading_aligned = true;
  DriverParams p;
  p.model = "aligned.ts";
  p.take_model_geometry(g, {});
  EXPECT_TRUE(p.grid.heading_aligned);
  DriverParams q;
  q.model = "aligned.ts";
  try {
    q.take_model_geometry(g, {"grid_heading_aligned"});
    ADD_FAILURE() << "accepted map-axis grids for a heading-aligned model";
  } catch (const std::invalid_argument& e) {
    const std::string why = e.what();
    EXPECT_NE(why.find("grid_heading_aligned false (driver) vs true (model)"), std::string::npos)
        << why;
  }
}

TEST(ObservationStreamTest, PersonReturnMarginMustBeSmall) {
  DriverParams p;
  p.person_return_margin = -0.1;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p.person_return_margin = std::nan("");
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p.person_return_margin = 0.0;
  EXPECT_NO_THROW(p.validate());
}

TEST(ObservationStreamTest, DetectionsWaitMustBeShorterThanTheTimeStep) {
  DriverParams p;
  p.detections_wait = p.time_step;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p.detections_wait = -0.1;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p.detections_wait = 0.1;
  EXPECT_NO_THROW(p.validate());
}

// A shielded model brings its obs-orca's values and the env's acceleration limit, which the
// shield applies after ORCA (ObsOrca::shield).
TEST(DriverParamsTest, AShieldedModelBringsItsObsOrcaValuesAndItsAccelerationLimit) {
  ModelGeometry g = unicycle_model();
  g.kinematics = "holonomic";
  g.shield = "obs-orca";
  g.robot_orca.pref_speed = 1.25;
  g.robot_radius = 0.3;
  g.orca_radius_pad = 0.01;
  g.robot_max_speed = 1.5;
  g.robot_max_accel = 1.5;
  DriverParams p;
  p.model = "shield.ts";
  p.take_model_geometry(g, {});
  EXPECT_EQ(p.model_shield, "obs-orca");
  EXPECT_TRUE(p.model_prior.empty());
  EXPECT_FALSE(p.gate.unicycle);
  EXPECT_EQ(p.obs_orca.robot_max_accel, 1.5);
  EXPECT_EQ(p.obs_orca.orca.pref_speed, 1.25);
  EXPECT_EQ(p.obs_orca.body.max_speed, 1.5);
  DriverParams plain;
  plain.model = "plain.ts";
  plain.take_model_geometry(unicycle_model(), {});
  EXPECT_TRUE(plain.model_shield.empty());
  EXPECT_EQ(plain.obs_orca.robot_max_accel, ObsOrcaParams().robot_max_accel);
}

}  // namespace
}  // namespace pas_ros
