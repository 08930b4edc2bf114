// Grids: cell geometry, REP-117 handling of scans, detection painting, scan vs analytic modes.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "pas/grid.h"
#include "pas/laser.h"
#include "pas/rng.h"

using namespace pas;

namespace {
int cell_of(double x, double y) {  // world offset from the robot -> row-major index (100 x 0.1 m)
  const int j = static_cast<int>(std::floor((x + 5.0) / 0.1));
  const int i = static_cast<int>(std::floor((y + 5.0) / 0.1));
  return i * 100 + j;
}
}  // namespace

TEST(GridTest, GroundTruthPaintsCellCentresStrictlyInside) {
  GridBuilder g(GridParams{}, LaserParams{});
  std::vector<std::uint8_t> out(10000);
  // A disk of radius 0.05 centred on a cell centre covers exactly that cell.
  const Circle d{Vec2(0.05 + 0.1 * 3, 0.05 - 0.1 * 2), 0.05};
  g.ground_truth(Vec2(0, 0), 0.0, &d, 1, out.data());
  int count = 0;
  for (auto c : out) count += c == kOccupied;
  EXPECT_EQ(count, 1);
  EXPECT_EQ(out[cell_of(0.35, -0.15)], kOccupied);
}

TEST(GridTest, ScanFreeUpToTheReturnThenUnknown) {
  LaserParams lp;
  GridBuilder g(GridParams{}, lp);
  std::vector<float> ranges(lp.num_beams, std::numeric_limits<float>::infinity());
  std::vector<std::uint8_t> out(10000);
  g.observation_from_scan(Vec2(0, 0), 0.0, ranges.data(), nullptr, 0, out.data());
  EXPECT_EQ(out[cell_of(1.0, 1.0)], kFree);
  EXPECT_EQ(out[cell_of(2.9, 0.0)], kFree);
  EXPECT_EQ(out[cell_of(3.1, 0.0)], kUnknown);  // beyond the 3 m field of view
  EXPECT_EQ(out[cell_of(4.5, 4.5)], kUnknown);
  // A wall at 1.5 m in every direction.
  std::fill(ranges.begin(), ranges.end(), 1.5f);
  g.observation_from_scan(Vec2(0, 0), 0.0, ranges.data(), nullptr, 0, out.data());
  EXPECT_EQ(out[cell_of(1.2, 0.0)], kFree);
  EXPECT_EQ(out[cell_of(1.8, 0.0)], kUnknown);
}

TEST(GridTest, NanAndOutOfRangeReadingsAreNeverFree) {
  LaserParams lp;
  lp.range_min = 0.15;
  lp.range_max = 10.0;
  GridBuilder g(GridParams{}, lp);
  std::vector<std::uint8_t> out(10000);
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), -std::numeric_limits<float>::infinity(),
                    0.1f, 12.0f, -1.0f}) {
    std::vector<float> ranges(lp.num_beams, bad);
    g.observation_from_scan(Vec2(0, 0), 0.0, ranges.data(), nullptr, 0, out.data());
    for (auto c : out) ASSERT_EQ(c, kUnknown) << "reading " << bad;
  }
}

TEST(GridTest, DetectionIsPaintedWholeEvenBeyondTheFieldOfView) {
  LaserParams lp;
  GridBuilder g(GridParams{}, lp);
  std::vector<float> ranges(lp.num_beams, std::numeric_limits<float>::infinity());
  std::vector<std::uint8_t> out(10000);
  const Circle person{Vec2(2.9, 0.0), 0.4};
  g.observation_from_scan(Vec2(0, 0), 0.0, ranges.data(), &person, 1, out.data());
  EXPECT_EQ(out[cell_of(3.2, 0.0)], kOccupied);
  EXPECT_EQ(out[cell_of(2.6, 0.0)], kOccupied);
}

TEST(GridTest, GridFollowsTheRobotPosition) {
  GridBuilder g(GridParams{}, LaserParams{});
  std::vector<std::uint8_t> a(10000), b(10000);
  const Circle d1{Vec2(1.0, 1.0), 0.3}, d2{Vec2(11.0, -4.0), 0.3};
  g.ground_truth(Vec2(0, 0), 0.0, &d1, 1, a.data());
  g.ground_truth(Vec2(10, -5), 0.0, &d2, 1, b.data());
  EXPECT_EQ(a, b);
}

TEST(GridTest, FarAwayAndNonFiniteDisksWriteNothing) {
  GridBuilder g(GridParams{}, LaserParams{});
  std::vector<std::uint8_t> out(10000, 7);
  const Circle disks[3] = {{Vec2(1e9, -1e9), 0.3},
                           {Vec2(std::numeric_limits<double>::quiet_NaN(), 0), 0.3},
                           {Vec2(0, 0), std::numeric_limits<double>::infinity()}};
  g.ground_truth(Vec2(0, 0), 0.0, disks, 2, out.data());
  for (auto c : out) ASSERT_EQ(c, kFree);
}

TEST(GridTest, ScanAndAnalyticAgreeOnRandomScenes) {
  LaserParams lp;
  GridBuilder g(GridParams{}, lp);
  Laser laser(lp);
  Rng rng(7);
  std::vector<float> ranges(lp.num_beams);
  std::vector<std::int16_t> ids(lp.num_beams);
  std::vector<std::uint8_t> scan_grid(10000), exact(10000), det(6);
  long differing = 0, seen = 0;
  for (int scene = 0; scene < 200; ++scene) {
    std::vector<Circle> disks;
    for (int h = 0; h < 6; ++h) {
      Circle c{Vec2(rng.uniform(-4, 4), rng.uniform(-4, 4)), rng.uniform(0.3, 0.4)};
      if (c.center.norm() > c.radius + 0.05) disks.push_back(c);
    }
    laser.scan(Vec2(0, 0), 0.0, disks.data(), static_cast<int>(disks.size()), nullptr, 0,
               ranges.data(), ids.data());
    std::vector<Circle> detected;
    std::vector<std::uint8_t> hit(disks.size(), 0);
    for (int k = 0; k < lp.num_beams; ++k)
      if (ids[k] >= 0 && ranges[k] < 3.0f) hit[ids[k]] = 1;
    for (std::size_t h = 0; h < disks.size(); ++h)
      if (hit[h]) detected.push_back(disks[h]);
    g.observation_from_scan(Vec2(0, 0), 0.0, ranges.data(), detected.data(),
                            static_cast<int>(detected.size()), scan_grid.data());
    g.observation_analytic(Vec2(0, 0), 0.0, disks.data(), static_cast<int>(disks.size()),
                           exact.data(), det.data());
    for (int c = 0; c < 10000; ++c) {
      differing += scan_grid[c] != exact[c];
      seen += exact[c] != kUnknown;
    }
  }
  // Edge cells only: well under 1% of the observed cells differ.
  EXPECT_LT(static_cast<double>(differing) / seen, 0.01) << differing << " of " << seen;
}
