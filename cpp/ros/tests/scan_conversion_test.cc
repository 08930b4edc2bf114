// Scan checks, resampling onto the builder's beams (REP-117 values), the frame stack and the
// static returns (the core env's wall painting, from the robot's side).
#include "pas_ros/scan_conversion.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "pas/crowd.h"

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

TEST(StaticReturns, ReturnsOnAPersonAreTheirsAllOthersStatic) {
  pas::LaserParams lp;
  lp.num_beams = 4;  // beams at -pi, -pi/2, 0, pi/2
  const float inf = std::numeric_limits<float>::infinity();
  // From a laser at (1, 1) facing +y the beams point along -y, +x, +y, -x: the one along +x ends
  // 0.4 m from a person at (3, 1), the one along -y on a wall; +inf, NaN and 0 (something nearer
  // than range_min) are no returns.
  const std::vector<pas::Circle> people = {{pas::Vec2(3.0, 1.0), 0.35}};
  std::vector<float> r = {2.0f, 1.6f, inf, 0.0f};
  std::vector<std::int16_t> ids(4, 7);
  pas_ros::static_returns(lp, pas::Vec2(1, 1), kPi / 2, r.data(), people, 0.1, ids.data());
  EXPECT_EQ(ids, (std::vector<std::int16_t>{0, -1, -1, -1}));
  r = {2.0f, 1.6f, std::numeric_limits<float>::quiet_NaN(), 2.5f};
  pas_ros::static_returns(lp, pas::Vec2(1, 1), kPi / 2, r.data(), people, 0.0, ids.data());
  EXPECT_EQ(ids, (std::vector<std::int16_t>{0, 0, -1, 0}));  // 0.4 m is beyond 0.35 + 0
  pas_ros::static_returns(lp, pas::Vec2(1, 1), kPi / 2, r.data(), {}, 0.1, ids.data());
  EXPECT_EQ(ids, (std::vector<std::int16_t>{0, 0, -1, 0}));
}

// The driver's grid of a wall scene equals the core env's cell for cell where the two
// classifications agree by construction: a perfect detector reports every human the laser hits
// within the grid's reach, every human's radius is the driver's person_radius, and no wall return
// lies within person_radius + margin of a detected human (steps where one does are skipped: there
// the driver gives the wall's return to the person, the core paints it).
TEST(StaticReturns, DriverGridOfACorridorEqualsTheCoreEnvs) {
  constexpr double kRadius = 0.35, kMargin = 0.1;
  pas::EnvParams ep;
  ep.scenario.layout = pas::Layout::kCorridor;
  ep.scenario.num_humans = 4;
  ep.scenario.human_radius_min = ep.scenario.human_radius_max = kRadius;
  ep.scenario.corridor_width = 3.0;
  ep.scenario.corridor_width_max = 4.0;
  ep.scenario.corridor_length = 12.0;
  ep.scenario.layout_angle_max = 2 * kPi;
  ep.obs_frames = 1;
  pas::CrowdEnv env(ep);
  pas_ros::ObservationStack stack(ep.grid, ep.laser, 1), bare(ep.grid, ep.laser, 1);
  const double reach = std::min(ep.grid.fov_radius, ep.laser.range_max);
  const int cells = ep.grid.num_cells();
  std::vector<std::uint8_t> core(cells);
  std::vector<std::int16_t> ids(ep.laser.num_beams);
  int compared = 0, with_walls = 0, with_people = 0;
  for (std::uint64_t seed = 1000; seed < 1004; ++seed) {
    env.reset(seed);
    for (int t = 0; t < 30; ++t) {
      if (t > 0 && env.step(0, 0).terminated) break;  // people walk; the robot stands
      std::vector<pas::Circle> people;
      for (const pas::Detection& d : env.detections()) people.push_back({d.disk.center, kRadius});
      const pas::Vec2 at = env.robot_position();
      const double th = env.robot_heading();
      const std::vector<float>& r = env.scan();
      pas_ros::static_returns(ep.laser, at, th, r.data(), people, kMargin, ids.data());
      bool agree = true, wall = false;
      for (int k = 0; k < ep.laser.num_beams; ++k) {
        if (!(r[k] > 0.0f) || !(r[k] < reach)) continue;
        const double a = th + ep.laser.angle_min() + k * ep.laser.angle_increment();
        const pas::Vec2 end = at + static_cast<double>(r[k]) * pas::Vec2(std::cos(a), std::sin(a));
        bool on_human = false;
        for (const pas::Circle& h : env.humans())
          on_human = on_human || std::abs((end - h.center).norm() - h.radius) < 1e-3;
        wall = wall || !on_human;
        if (!on_human && ids[k] < 0) agree = false;  // a wall return given to a person
      }
      if (!agree) continue;
      stack.push(at, th, r.data(), people, ids.data());
      bare.push(at, th, r.data(), people);
      env.copy_obs_stack(core.data());
      ASSERT_TRUE(std::equal(core.begin(), core.end(), stack.newest()))
          << "seed " << seed << " step " << t;
      ++compared;
      with_walls += wall && !std::equal(core.begin(), core.end(), bare.newest());
      with_people += !people.empty();
    }
  }
  EXPECT_GE(compared, 80);
  EXPECT_GE(with_walls, 80);  // walls are always within 2 m in a 3-4 m corridor
  EXPECT_GE(with_people, 10);
}
