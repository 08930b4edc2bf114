// Per-episode scenario ranges: crowd size, humans who see the robot, detector fault levels.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <stdexcept>
#include <vector>

#include "pas/crowd.h"

using namespace pas;

namespace {

// The robot at rest at the origin's left, its goal far behind it, and one human walking
// straight at it from 3 m.
Scene head_on_scene() {
  Scene s;
  s.robot_position = {-4.0, 0.0};
  s.humans = {{{-1.0, 0.0}, 0.3}};
  s.human_goals = {{-7.0, 0.0}};
  return s;
}

// The smallest surface gap robot-human over 30 steps of a robot that stands still.
double closest_gap(double robot_visible) {
  EnvParams p;
  p.scenario.num_humans = 1;
  p.scenario.robot_visible = robot_visible;
  CrowdEnv e(p);
  e.reset(7);
  e.set_scene(head_on_scene());
  double gap = 1e9;
  for (int t = 0; t < 30; ++t) {
    const StepResult r = e.step(0.0, 0.0);
    gap = std::min(gap, static_cast<double>(r.min_dist));
    if (r.terminated) break;
  }
  return gap;
}

}  // namespace

TEST(RandomizeTest, CrowdSizeIsDrawnPerEpisodeWithinTheRange) {
  EnvParams p;
  p.scenario.num_humans = 2;
  p.scenario.num_humans_max = 9;
  CrowdEnv e(p), f(p);
  std::set<int> sizes;
  for (std::uint64_t seed = 0; seed < 400; ++seed) {
    e.reset(seed);
    sizes.insert(e.num_humans());
    f.reset(seed);
    ASSERT_EQ(f.num_humans(), e.num_humans());  // the seed decides
    ASSERT_EQ(e.humans().size(), e.human_goals().size());
    for (int t = 0; t < 3; ++t) e.step(0.5, 0.5);
  }
  EXPECT_EQ(sizes, (std::set<int>{2, 3, 4, 5, 6, 7, 8, 9}));
}

TEST(RandomizeTest, ARangeOfOneValueIsThatCrowdInEveryEpisode) {
  EnvParams fixed, ranged;
  ranged.scenario.num_humans_max = 6;  // [6, 6]: the draw is taken, the crowd is the same size
  CrowdEnv a(fixed), b(ranged);
  a.reset(11);
  b.reset(11);
  ASSERT_EQ(b.num_humans(), 6);
  for (int h = 0; h < 6; ++h) EXPECT_EQ(a.humans()[h].center, b.humans()[h].center);
}

TEST(RandomizeTest, HumansWhoSeeTheRobotGoAroundIt) {
  EXPECT_LT(closest_gap(0.0), 0.0);  // walks into the robot: a collision
  EXPECT_GT(closest_gap(1.0), 0.0);  // avoids it
}

TEST(RandomizeTest, VisibilityIsDrawnPerEpisodeWithItsProbability) {
  EnvParams p;
  p.scenario.robot_visible = 0.3;
  CrowdEnv e(p);
  int seen = 0;
  const int n = 2000;
  for (int seed = 0; seed < n; ++seed) {
    e.reset(seed);
    seen += e.robot_visible();
  }
  EXPECT_NEAR(seen / static_cast<double>(n), 0.3, 0.04);  // ~4 standard errors
  EnvParams never;
  CrowdEnv g(never);
  g.reset(3);
  EXPECT_FALSE(g.robot_visible());
}

TEST(RandomizeTest, DetectorLevelsAreDrawnWithinTheirRanges) {
  EnvParams p;
  p.detector.miss_prob = 0.1;
  p.detector.miss_prob_max = 0.4;
  p.detector.latency_steps_max = 2;
  CrowdEnv e(p);
  std::set<int> latencies;
  double lo = 1, hi = 0;
  for (int seed = 0; seed < 300; ++seed) {
    e.reset(seed);
    const DetectorParams& d = e.detector_levels();
    lo = std::min(lo, d.miss_prob);
    hi = std::max(hi, d.miss_prob);
    latencies.insert(d.latency_steps);
    EXPECT_EQ(d.false_positives, 0.0);
  }
  EXPECT_GE(lo, 0.1);
  EXPECT_LT(hi, 0.4);
  EXPECT_LT(lo, 0.15);
  EXPECT_GT(hi, 0.35);
  EXPECT_EQ(latencies, (std::set<int>{0, 1, 2}));
}

TEST(RandomizeTest, ALatencyDrawnPerEpisodeDelaysLikeAFixedOne) {
  // An episode whose drawn latency is k sees the detections a fixed latency k gives.
  EnvParams ranged;
  ranged.detector.latency_steps_max = 3;
  CrowdEnv r(ranged);
  for (int seed = 0; seed < 40; ++seed) {
    r.reset(seed);
    EnvParams fixed;
    fixed.detector.latency_steps = r.detector_levels().latency_steps;
    CrowdEnv f(fixed);
    f.reset(seed);
    for (int t = 0; t < 8; ++t) {
      ASSERT_EQ(r.detections().size(), f.detections().size()) << "seed " << seed << " t " << t;
      for (std::size_t k = 0; k < f.detections().size(); ++k)
        ASSERT_EQ(r.detections()[k].disk.center, f.detections()[k].disk.center);
      r.step(0.4, 0.2);
      f.step(0.4, 0.2);
    }
  }
}

TEST(RandomizeTest, BadRangesAreRefusedNamingThem) {
  EnvParams p;
  p.scenario.num_humans_max = 3;  // below num_humans = 6
  try {
    CrowdEnv e(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("num_humans_max"), std::string::npos);
  }
  p = EnvParams{};
  p.detector.miss_prob = 0.5;
  p.detector.miss_prob_max = 0.2;
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
  p = EnvParams{};
  p.scenario.robot_visible = 1.5;
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
  p = EnvParams{};
  p.grid_source = GridSource::kAnalytic;
  p.detector.latency_steps_max = 1;  // a fault range needs the scan's detections
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
}
