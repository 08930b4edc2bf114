// The built-in laser-cluster person detector against scans cast by the core's laser.
#include "pas_ros/cluster_detector.h"

#include <cmath>

#include <gtest/gtest.h>

#include "pas/laser.h"

namespace {

pas_ros::ScanData cast(const std::vector<pas::Circle>& disks, const std::vector<pas::Segment>& segs) {
  pas::LaserParams lp;
  lp.num_beams = 1440;
  pas::Laser laser(lp);
  pas_ros::ScanData s;
  s.angle_min = lp.angle_min();
  s.angle_increment = lp.angle_increment();
  s.range_min = 0.15;
  s.range_max = 25.0;
  s.ranges.resize(lp.num_beams);
  laser.scan(pas::Vec2(0, 0), 0.0, disks.data(), static_cast<int>(disks.size()), segs.data(),
             static_cast<int>(segs.size()), s.ranges.data(), nullptr);
  return s;
}

}  // namespace

TEST(ClusterDetector, FindsPeopleNearTheirCentres) {
  const std::vector<pas::Circle> people = {{pas::Vec2(2.0, 0.0), 0.3},
                                           {pas::Vec2(-1.0, 1.5), 0.3},
                                           {pas::Vec2(0.0, -2.5), 0.35}};
  pas_ros::ClusterParams p;
  const auto found = pas_ros::detect_people(cast(people, {}), p);
  ASSERT_EQ(found.size(), people.size());
  for (const auto& h : people) {
    double best = 1e9;
    for (const auto& f : found) best = std::min(best, (f - h.center).norm());
    EXPECT_LT(best, 0.1);
  }
}

TEST(ClusterDetector, IgnoresWallsAndFarThings) {
  pas_ros::ClusterParams p;
  const std::vector<pas::Segment> wall = {{pas::Vec2(1.5, -3), pas::Vec2(1.5, 3)}};
  const std::vector<pas::Circle> far = {{pas::Vec2(6.0, 0.0), 0.3}};
  EXPECT_TRUE(pas_ros::detect_people(cast({}, wall), p).empty());
  EXPECT_TRUE(pas_ros::detect_people(cast(far, {}), p).empty());
}

TEST(ClusterDetector, PersonAcrossTheScanSeamIsOne) {
  pas_ros::ClusterParams p;
  const std::vector<pas::Circle> behind = {{pas::Vec2(-2.0, 0.0), 0.3}};  // at +-pi
  const auto found = pas_ros::detect_people(cast(behind, {}), p);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_LT((found[0] - pas::Vec2(-2.0, 0.0)).norm(), 0.1);
}
