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
                                          double stamp) {
  geometry_msgs::TransformStamped t;
  t.header.frame_id = parent;
  t.header.stamp = ros::Time(stamp);
  t.child_frame_id = child;
  t.transform.rotation.w = 1.0;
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

// A stream with a goal, TF and odometry up to kT0 + 1 s; records each observation's O_t.
struct World {
  DriverParams p;
  tf2::BufferCore tf;
  std::vector<std::vector<std::uint8_t>> grids;
  std::vector<double> sent_at;
  std::unique_ptr<ObservationStream> stream;

  explicit World(double detections_wait, bool static_returns = true) {
    p.detections_wait = detections_wait;
    p.static_returns = static_returns;
    ObservationStream::Hooks hooks;
    hooks.observation = [this](const ObservationStream::Observation& ob,
                               const ObservationStream::Now& now) {
      const int n = p.grid.size * p.grid.size;
      grids.emplace_back(ob.newest, ob.newest + n);
      sent_at.push_back(now.steady);
    };
    stream = std::make_unique<ObservationStream>(p, tf, hooks);
    tf2_msgs::TFMessage fixed, moving;
    fixed.transforms.push_back(transform("base_link", "laser", kT0));
    for (int k = 0; k <= 20; ++k) moving.transforms.push_back(transform("map", "base_link", kT0 + 0.05 * k));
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

  // Whether O_t of observation k has an occupied cell within 0.15 m of (x, y) (robot-centred,
  // map-aligned, row along +y; the robot is at the origin).
  bool occupied_near(std::size_t k, double x, double y) const {
    const int n = p.grid.size;
    const double res = p.grid.resolution, half = n * res / 2;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double cx = -half + (c + 0.5) * res, cy = -half + (r + 0.5) * res;
        if (std::hypot(cx - x, cy - y) <= 0.15 && grids[k][r * n + c] == 2) return true;
      }
    return false;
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

}  // namespace
}  // namespace pas_ros
