// Laser: REP-117 conventions and geometry of single disks and segments.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "pas/laser.h"

using pas::Circle;
using pas::Laser;
using pas::LaserParams;
using pas::Segment;
using pas::Vec2;

namespace {
constexpr double kPi = 3.141592653589793;

int beam_at(const Laser& l, double angle) {
  return static_cast<int>(std::lround((angle - l.params().angle_min()) / l.params().angle_increment()));
}
}  // namespace

TEST(LaserTest, EmptySceneReadsInfinity) {
  Laser laser(LaserParams{});
  std::vector<float> r(1440);
  std::vector<std::int16_t> ids(1440);
  laser.scan(Vec2(1, 2), 0.3, nullptr, 0, nullptr, 0, r.data(), ids.data());
  for (int k = 0; k < 1440; ++k) {
    EXPECT_TRUE(std::isinf(r[k]) && r[k] > 0);
    EXPECT_EQ(ids[k], -1);
  }
}

TEST(LaserTest, DiskStraightAheadGivesNearSurface) {
  Laser laser(LaserParams{});
  const Circle disk{Vec2(2.0, 0.0), 0.5};
  std::vector<float> r(1440);
  std::vector<std::int16_t> ids(1440);
  laser.scan(Vec2(0, 0), 0.0, &disk, 1, nullptr, 0, r.data(), ids.data());
  const int k = beam_at(laser, 0.0);
  EXPECT_NEAR(r[k], 1.5, 1e-6);
  EXPECT_EQ(ids[k], 0);
  // Behind the robot nothing.
  EXPECT_TRUE(std::isinf(r[beam_at(laser, kPi - 1e-9) % 1440]));
  // The disk subtends +-asin(0.25) = +-14.48 degrees.
  EXPECT_FALSE(std::isinf(r[beam_at(laser, 0.25)]));
  EXPECT_TRUE(std::isinf(r[beam_at(laser, 0.26)]));
}

TEST(LaserTest, HeadingRotatesTheSensorFrame) {
  Laser laser(LaserParams{});
  const Circle disk{Vec2(0.0, 3.0), 0.3};
  std::vector<float> r(1440);
  laser.scan(Vec2(0, 0), kPi / 2, &disk, 1, nullptr, 0, r.data(), nullptr);
  EXPECT_NEAR(r[beam_at(laser, 0.0)], 2.7, 1e-6);
}

TEST(LaserTest, NearestDiskWins) {
  Laser laser(LaserParams{});
  const Circle disks[2] = {{Vec2(4.0, 0.0), 0.3}, {Vec2(2.0, 0.0), 0.3}};
  std::vector<float> r(1440);
  std::vector<std::int16_t> ids(1440);
  laser.scan(Vec2(0, 0), 0.0, disks, 2, nullptr, 0, r.data(), ids.data());
  EXPECT_NEAR(r[beam_at(laser, 0.0)], 1.7, 1e-6);
  EXPECT_EQ(ids[beam_at(laser, 0.0)], 1);
}

TEST(LaserTest, InsideADiskReadsZeroEverywhere) {
  Laser laser(LaserParams{});
  const Circle disk{Vec2(0.1, 0.0), 0.4};
  std::vector<float> r(1440);
  laser.scan(Vec2(0, 0), 0.0, &disk, 1, nullptr, 0, r.data(), nullptr);
  for (float v : r) EXPECT_EQ(v, 0.0f);
}

TEST(LaserTest, SegmentAndRangeMax) {
  LaserParams p;
  p.range_max = 5.0;
  Laser laser(p);
  const Segment wall{Vec2(3.0, -10.0), Vec2(3.0, 10.0)};
  std::vector<float> r(1440);
  laser.scan(Vec2(0, 0), 0.0, nullptr, 0, &wall, 1, r.data(), nullptr);
  EXPECT_NEAR(r[beam_at(laser, 0.0)], 3.0, 1e-6);
  const int k = beam_at(laser, 0.5);
  const double angle = laser.params().angle_min() + k * laser.params().angle_increment();
  EXPECT_NEAR(r[k], 3.0 / std::cos(angle), 1e-5);
  EXPECT_TRUE(std::isinf(r[beam_at(laser, 1.2)]));  // 3/cos(1.2) = 8.3 m > range_max
}

TEST(LaserTest, PartialFieldOfView) {
  LaserParams p;
  p.fov = kPi;
  p.num_beams = 181;
  Laser laser(p);
  EXPECT_NEAR(laser.params().angle_min(), -kPi / 2, 1e-12);
  EXPECT_NEAR(laser.params().angle_increment(), kPi / 180, 1e-12);
  const Circle behind{Vec2(-2.0, 0.0), 0.5};
  std::vector<float> r(181);
  laser.scan(Vec2(0, 0), 0.0, &behind, 1, nullptr, 0, r.data(), nullptr);
  for (float v : r) EXPECT_TRUE(std::isinf(v));
}

TEST(LaserTest, InvalidParametersThrow) {
  LaserParams p;
  p.num_beams = 0;
  EXPECT_THROW(Laser{p}, std::invalid_argument);
  p = LaserParams{};
  p.fov = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Laser{p}, std::invalid_argument);
  p = LaserParams{};
  p.range_max = -1;
  EXPECT_THROW(Laser{p}, std::invalid_argument);
}

TEST(LaserTest, MoreDisksThanHitIdsCanNameThrow) {
  LaserParams p;
  p.num_beams = 8;
  Laser laser(p);
  std::vector<Circle> disks(32769, Circle{Vec2(50.0, 0.0), 0.1});
  std::vector<float> r(8);
  std::vector<std::int16_t> ids(8);
  EXPECT_THROW(laser.scan(Vec2(0, 0), 0.0, disks.data(), 32769, nullptr, 0, r.data(), ids.data()),
               std::invalid_argument);
  // Without ids there is nothing to wrap; with 32768 the last id is 32767.
  EXPECT_NO_THROW(laser.scan(Vec2(0, 0), 0.0, disks.data(), 32769, nullptr, 0, r.data(), nullptr));
  EXPECT_NO_THROW(laser.scan(Vec2(0, 0), 0.0, disks.data(), 32768, nullptr, 0, r.data(), ids.data()));
}
