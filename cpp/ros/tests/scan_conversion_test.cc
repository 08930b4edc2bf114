// Scan checks, resampling onto the builder's beams (REP-117 values) and the frame stack.
#include "pas_ros/scan_conversion.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

using pas_ros::ScanData;

namespace {
constexpr double kPi = 3.14159265358979323846;

ScanData full_scan(int n, float r) {
  ScanData s;
  s.angle_min = -kPi;
  s.angle_increment = 2 * kPi / n;
  s.range_min = 0.15;
  s.range_max = 25.0;
  s.ranges.assign(n, r);
  return s;
}
double angle_max(const ScanData& s) {
  return s.angle_min + s.angle_increment * (s.ranges.size() - 1);
}
}  // namespace

TEST(CheckScan, AcceptsRplidarLikeRejectsMalformed) {
  ScanData s = full_scan(1600, 2.0f);
  EXPECT_EQ(pas_ros::check_scan(s, angle_max(s)), "");
  EXPECT_NE(pas_ros::check_scan(s, angle_max(s) + 0.5), "");  // count vs angles
  ScanData z = s;
  z.angle_increment = 0;
  EXPECT_NE(pas_ros::check_scan(z, 0.0), "");
  ScanData nan = s;
  nan.angle_min = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(pas_ros::check_scan(nan, angle_max(s)), "");
  ScanData r = s;
  r.range_max = 0.1;
  EXPECT_NE(pas_ros::check_scan(r, angle_max(s)), "");
  ScanData e = s;
  e.ranges.clear();
  EXPECT_NE(pas_ros::check_scan(e, 0.0), "");
}

TEST(ResampleScan, Rep117Values) {
  ScanData s = full_scan(720, 2.0f);
  s.ranges[0] = std::numeric_limits<float>::quiet_NaN();     // at -pi
  s.ranges[360] = std::numeric_limits<float>::infinity();     // at 0
  s.ranges[180] = -std::numeric_limits<float>::infinity();    // at -pi/2
  s.ranges[540] = 0.05f;                                      // below range_min
  pas::LaserParams lp;
  lp.num_beams = 1440;
  std::vector<float> out(1440);
  pas_ros::resample_scan(s, lp, 0.0, out.data());
  EXPECT_TRUE(std::isnan(out[0]));
  EXPECT_TRUE(std::isinf(out[720]) && out[720] > 0);
  EXPECT_EQ(out[360], 0.0f);
  EXPECT_TRUE(std::isnan(out[1080]));
  EXPECT_EQ(out[100], 2.0f);
}

TEST(ResampleScan, ClockwiseAndPartialScans) {
  // A clockwise 180-degree scan in front: beams behind are unknown.
  ScanData s;
  s.angle_min = kPi / 2;
  s.angle_increment = -kPi / 359;
  s.range_min = 0.1;
  s.range_max = 10;
  s.ranges.assign(360, 3.0f);
  s.ranges[0] = 1.0f;  // at +pi/2 (left)
  pas::LaserParams lp;
  lp.num_beams = 360;
  std::vector<float> out(360);
  pas_ros::resample_scan(s, lp, 0.0, out.data());
  EXPECT_TRUE(std::isnan(out[0]));      // -pi: behind
  EXPECT_EQ(out[180], 3.0f);            // 0: ahead
  EXPECT_EQ(out[270], 1.0f);            // +pi/2
}

TEST(ObservationStack, PadsWithFirstFrameThenShifts) {
  pas::GridParams gp;
  gp.size = 20;
  gp.resolution = 0.2;
  pas::LaserParams lp;
  lp.num_beams = 360;
  pas_ros::ObservationStack st(gp, lp, 4);
  std::vector<float> far(360, std::numeric_limits<float>::infinity());
  st.push(pas::Vec2(0, 0), 0.0, far.data(), {});
  std::vector<std::uint8_t> buf(4 * 400);
  st.copy_stack(buf.data());
  for (int k = 1; k < 4; ++k)
    EXPECT_TRUE(std::equal(buf.begin(), buf.begin() + 400, buf.begin() + k * 400));
  // A person right next to the robot appears in the newest frame only.
  st.push(pas::Vec2(0, 0), 0.0, far.data(), {pas::Circle{pas::Vec2(1.0, 0.0), 0.3}});
  st.copy_stack(buf.data());
  const int cell = 10 * 20 + 15;  // (x = 1.1, y = 0.1) from the robot
  EXPECT_EQ(buf[3 * 400 + cell], pas::kOccupied);
  EXPECT_EQ(buf[2 * 400 + cell], pas::kFree);
  EXPECT_EQ(st.newest()[cell], pas::kOccupied);
  std::vector<std::int8_t> occ(400);
  pas_ros::to_occupancy_values(st.newest(), 400, occ.data());
  EXPECT_EQ(occ[cell], 100);
  EXPECT_EQ(occ[0], 0);  // the corner cell is 2.7 m away, inside the 3 m field of view: free
}

TEST(ObservationStack, NanScanIsUnknownNeverFree) {
  pas::GridParams gp;
  gp.size = 20;
  gp.resolution = 0.2;
  pas::LaserParams lp;
  lp.num_beams = 360;
  pas_ros::ObservationStack st(gp, lp, 1);
  std::vector<float> nan(360, std::numeric_limits<float>::quiet_NaN());
  st.push(pas::Vec2(0, 0), 0.0, nan.data(), {});
  for (int i = 0; i < 400; ++i) EXPECT_EQ(st.newest()[i], pas::kUnknown);
}
