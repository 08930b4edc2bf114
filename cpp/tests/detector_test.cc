// Person-detector faults: a faultless detector is the perfect one of before, each fault has the
// effect and the statistics it documents, and everything stays deterministic per seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "batch_buffers.h"
#include "pas/batch_env.h"
#include "pas/crowd.h"
#include "pas/detector.h"

using namespace pas;

namespace {

EnvParams faulty_params() {
  EnvParams p;
  p.detector.miss_prob = 0.3;
  p.detector.false_positives = 1.0;
  p.detector.position_noise = 0.1;
  p.detector.latency_steps = 2;
  return p;
}

// The newest frame of the observation stack.
std::vector<std::uint8_t> newest_obs(const CrowdEnv& e) {
  const std::size_t cells = e.params().grid.num_cells();
  std::vector<std::uint8_t> stack(e.params().obs_frames * cells);
  e.copy_obs_stack(stack.data());
  return {stack.end() - cells, stack.end()};
}

// A scene with the robot at rest far from its goal and one human: standing still (goal = its
// position) or walking to `human_goal`.
Scene one_human_scene(const Vec2& robot, const Vec2& human, const Vec2& human_goal) {
  Scene s;
  s.robot_position = robot;
  s.humans = {{human, 0.35}};
  s.human_goals = {human_goal};
  return s;
}

}  // namespace

TEST(DetectorAlignTest, ZeroFaultsGiveThePerfectDetectorOverAWholeEpisode) {
  // The perfect detector, rebuilt here from its definition: every human with a laser return
  // within the field of view is painted whole at its true position.
  EnvParams p;
  CrowdEnv e(p);
  Laser laser(p.laser);
  GridBuilder grids(p.grid, p.laser);
  std::vector<float> ranges(p.laser.num_beams);
  std::vector<std::int16_t> ids(p.laser.num_beams);
  std::vector<std::uint8_t> want(p.grid.num_cells());
  RobotOrcaParams orca;
  int steps_with_detections = 0;
  e.reset(1003);
  for (int t = 0; t < 200; ++t) {
    laser.scan(e.robot_position(), e.robot_heading(), e.humans().data(), e.num_humans(), nullptr,
               0, ranges.data(), ids.data());
    std::vector<std::uint8_t> seen(e.num_humans(), 0);
    for (int k = 0; k < p.laser.num_beams; ++k)
      if (ids[k] >= 0 && ranges[k] < p.grid.fov_radius) seen[ids[k]] = 1;
    std::vector<Circle> visible;
    for (int h = 0; h < e.num_humans(); ++h)
      if (seen[h]) visible.push_back(e.humans()[h]);
    grids.observation_from_scan(e.robot_position(), e.robot_heading(), ranges.data(),
                                visible.data(), static_cast<int>(visible.size()), want.data());
    ASSERT_EQ(newest_obs(e), want) << "step " << t;
    ASSERT_EQ(e.detected(), seen) << "step " << t;
    ASSERT_EQ(e.detections().size(), visible.size());
    for (std::size_t k = 0; k < visible.size(); ++k) {
      ASSERT_EQ(e.detections()[k].disk.center, visible[k].center);  // bit for bit
      ASSERT_EQ(e.detections()[k].disk.radius, visible[k].radius);
    }
    steps_with_detections += !visible.empty();
    const Vec2 a = e.orca_action(false, orca);
    const StepResult r = e.step(a.x(), a.y());
    if (r.terminated || r.truncated) break;
  }
  EXPECT_GT(steps_with_detections, 5);  // the episode did exercise the detector
}

TEST(DetectorTest, FaultsChangeOnlyWhatTheRobotObserves) {
  EnvParams clean;
  clean.gt_frames = 2;
  EnvParams faulty = faulty_params();
  faulty.gt_frames = 2;
  CrowdEnv a(clean), b(faulty);
  a.reset(1010);
  b.reset(1010);
  const std::size_t cells = clean.grid.num_cells();
  std::vector<std::uint8_t> ga(2 * cells), gb(2 * cells);
  int obs_differ = 0;
  for (int t = 0; t < 120; ++t) {
    const double ax = std::cos(0.1 * t), ay = std::sin(0.13 * t);
    const StepResult ra = a.step(ax, ay), rb = b.step(ax, ay);
    ASSERT_EQ(ra.reward, rb.reward);
    ASSERT_EQ(ra.code, rb.code);
    ASSERT_EQ(ra.min_dist, rb.min_dist);
    ASSERT_EQ(a.robot_position(), b.robot_position());
    for (int h = 0; h < a.num_humans(); ++h) ASSERT_EQ(a.humans()[h].center, b.humans()[h].center);
    a.copy_gt_stack(ga.data());
    b.copy_gt_stack(gb.data());
    ASSERT_EQ(ga, gb);
    obs_differ += newest_obs(a) != newest_obs(b);
  }
  EXPECT_GT(obs_differ, 60);
}

TEST(DetectorTest, MissProbabilityOneDetectsNoOne) {
  EnvParams p;
  p.detector.miss_prob = 1.0;
  CrowdEnv e(p);
  e.reset(1001);
  RobotOrcaParams orca;
  for (int t = 0; t < 200; ++t) {
    EXPECT_TRUE(e.detections().empty());
    for (int h = 0; h < e.num_humans(); ++h) EXPECT_EQ(e.detected()[h], 0);
    for (std::uint8_t c : newest_obs(e)) ASSERT_NE(c, kOccupied) << "step " << t;
    const Vec2 a = e.orca_action(false, orca);
    const StepResult r = e.step(a.x(), a.y());
    if (r.terminated || r.truncated) break;
  }
}

TEST(DetectorTest, MissProbabilityIsTheFractionMissed) {
  DetectorParams p;
  p.miss_prob = 0.25;
  Detector d(p, LaserParams{}, 0.35, 0.65, 3.0);
  d.reset(7);
  const std::vector<Circle> humans = {{{1.0, 0.0}, 0.3}, {{0.0, 2.0}, 0.4}};
  const std::uint8_t visible[] = {1, 1};
  const int n = 20000;
  int kept = 0;
  for (int t = 0; t < n; ++t) kept += static_cast<int>(d.update(t, {0, 0}, 0.0, humans.data(), visible, 2).size());
  // sd of the kept fraction: sqrt(0.25 * 0.75 / 40000) = 0.0022.
  EXPECT_NEAR(kept / (2.0 * n), 0.75, 0.01);
}

TEST(DetectorStatisticalTest, PositionNoiseHasTheGivenSpread) {
  DetectorParams p;
  p.position_noise = 0.2;
  Detector d(p, LaserParams{}, 0.35, 0.65, 3.0);
  d.reset(11);
  const Circle human{{1.5, -0.5}, 0.33};
  const std::uint8_t visible[] = {1};
  const int n = 20000;
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  int within_one_sd = 0;
  for (int t = 0; t < n; ++t) {
    const auto& out = d.update(t, {0, 0}, 0.0, &human, visible, 1);
    ASSERT_EQ(out.size(), 1u);
    ASSERT_EQ(out[0].id, 0);
    ASSERT_EQ(out[0].disk.radius, human.radius);
    const Vec2 e = out[0].disk.center - human.center;
    sx += e.x(), sy += e.y(), sxx += e.x() * e.x(), syy += e.y() * e.y(), sxy += e.x() * e.y();
    within_one_sd += std::abs(e.x()) < 0.2;
  }
  // Standard errors: mean 0.2 / sqrt(n) = 0.0014, sd about 0.2 / sqrt(2 n) = 0.001; a noise of
  // the wrong scale (variance for sd, a sqrt(2) factor, one axis only) misses by far more.
  EXPECT_NEAR(sx / n, 0.0, 0.007);
  EXPECT_NEAR(sy / n, 0.0, 0.007);
  EXPECT_NEAR(std::sqrt(sxx / n), 0.2, 0.006);
  EXPECT_NEAR(std::sqrt(syy / n), 0.2, 0.006);
  EXPECT_NEAR(sxy / n / 0.04, 0.0, 0.03);  // independent axes
  EXPECT_NEAR(within_one_sd / static_cast<double>(n), 0.6827, 0.012);  // Gaussian, not uniform
}

TEST(DetectorStatisticalTest, FalsePositivesArePoissonWithTheGivenRate) {
  DetectorParams p;
  p.false_positives = 1.5;
  LaserParams laser;
  laser.fov = kPi / 2;  // a forward quarter: phantoms only in it
  Detector d(p, laser, 0.35, 0.65, 3.0);
  d.reset(5);
  const int n = 20000;
  double sum = 0, sum2 = 0, r2 = 0;
  int phantoms = 0;
  const double heading = 1.0;
  const Vec2 robot(2.0, -1.0);
  for (int t = 0; t < n; ++t) {
    const auto& out = d.update(t, robot, heading, nullptr, nullptr, 0);
    sum += out.size();
    sum2 += out.size() * out.size();
    for (const Detection& det : out) {
      ASSERT_EQ(det.id, -1);
      ASSERT_EQ(det.disk.radius, 0.35);
      const Vec2 v = det.disk.center - robot;
      const double r = v.norm();
      ASSERT_GE(r, 0.65 - 1e-12);
      ASSERT_LT(r, 3.0);
      ASSERT_LE(std::abs(std::remainder(std::atan2(v.y(), v.x()) - heading, kTwoPi)),
                kPi / 4 + 1e-9);
      r2 += r * r;
      ++phantoms;
    }
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  // Standard errors: mean sqrt(1.5 / n) = 0.009, variance about 0.02.
  EXPECT_NEAR(mean, 1.5, 0.035);
  EXPECT_NEAR(var, 1.5, 0.1);
  // Uniform by area in the annulus: E[r^2] = (r0^2 + r1^2) / 2.
  EXPECT_NEAR(r2 / phantoms, (0.65 * 0.65 + 9.0) / 2, 0.05);
}

TEST(DetectorTest, FalsePositivesArePaintedInTheEnv) {
  EnvParams p;
  p.scenario.num_humans = 0;
  p.detector.false_positives = 2.0;
  CrowdEnv e(p);
  Scene empty;
  empty.robot_position = {3.0, 3.0};
  e.set_scene(empty);
  int total = 0;
  const int n = 400;
  for (int t = 0; t < n; ++t) {
    for (const Detection& d : e.detections()) {
      EXPECT_EQ(d.id, -1);
      EXPECT_DOUBLE_EQ(d.disk.radius, 0.35);  // (0.3 + 0.4) / 2
    }
    if (!e.detections().empty()) {
      const std::vector<std::uint8_t> obs = newest_obs(e);
      EXPECT_NE(std::count(obs.begin(), obs.end(), kOccupied), 0);
    }
    total += static_cast<int>(e.detections().size());
    e.step(0.0, 0.0);
  }
  EXPECT_NEAR(total / static_cast<double>(n), 2.0, 0.25);  // sd of the mean 0.07
}

TEST(DetectorTest, LatencyShiftsDetectionsByExactlyKSteps) {
  const int k = 3;
  EnvParams now, late;
  now.scenario.num_humans = late.scenario.num_humans = 1;
  late.detector.latency_steps = k;
  CrowdEnv a(now), b(late);
  // A human walking past the robot, in view all along.
  const Scene scene = one_human_scene({3.0, 3.0}, {2.0, 4.5}, {2.0, 0.5});
  a.set_scene(scene);
  b.set_scene(scene);
  std::vector<std::vector<Detection>> history;
  const int n = 12;
  for (int t = 0; t < n; ++t) {
    history.push_back(a.detections());
    ASSERT_EQ(a.detections().size(), 1u) << "step " << t;
    if (t < k) {
      EXPECT_TRUE(b.detections().empty()) << "step " << t;
      EXPECT_EQ(b.detected()[0], 0);
    } else {
      ASSERT_EQ(b.detections().size(), 1u) << "step " << t;
      EXPECT_EQ(b.detections()[0].disk.center, history[t - k][0].disk.center) << "step " << t;
      EXPECT_EQ(b.detected()[0], 1);
    }
    a.step(0.0, 0.0);
    b.step(0.0, 0.0);
    ASSERT_EQ(a.humans()[0].center, b.humans()[0].center);
  }
  // The human moved, so a shift by any other number of steps would not match.
  EXPECT_GT((history[n - 1][0].disk.center - history[0][0].disk.center).norm(), 1.0);
  for (int t = 1; t < n; ++t) EXPECT_NE(history[t][0].disk.center, history[t - 1][0].disk.center);
}

TEST(DetectorTest, AnalyticGridsRefuseFaults) {
  EnvParams p = faulty_params();
  p.grid_source = GridSource::kAnalytic;
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
  p.detector = DetectorParams{};
  EXPECT_NO_THROW(CrowdEnv{p});
}

TEST(DetectorTest, InvalidParametersThrowNamingThem) {
  auto message = [](DetectorParams d) {
    EnvParams p;
    p.detector = d;
    try {
      CrowdEnv e(p);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  DetectorParams d;
  d.miss_prob = 1.01;
  EXPECT_NE(message(d).find("detector.miss_prob"), std::string::npos);
  d = {};
  d.false_positives = -0.1;
  EXPECT_NE(message(d).find("detector.false_positives"), std::string::npos);
  d = {};
  d.position_noise = std::nan("");
  EXPECT_NE(message(d).find("detector.position_noise"), std::string::npos);
  d = {};
  d.latency_steps = kMaxDetectorLatency + 1;
  EXPECT_NE(message(d).find("detector.latency_steps"), std::string::npos);
}

TEST(DetectorDeterministicTest, SameSeedSameFaultsForEveryBatchSizeAndThreadCount) {
  // obs-orca under faults: the faults steer the robot, so any difference shows in everything.
  const EnvParams p = faulty_params();
  struct Run {
    std::vector<std::vector<std::uint8_t>> obs;  // per step, envs 0 and 1
    std::vector<std::vector<float>> state;
    std::vector<int> end_steps;
  };
  auto run = [&p](int num_envs, int threads) {
    BatchEnv env(num_envs, p, 1000, threads);
    test_support::RequiredBuffers b(env);
    const std::size_t frame = p.obs_frames * p.grid.num_cells();
    std::vector<float> actions(2 * num_envs);
    Run out;
    bool live[2] = {true, true};  // compare the first episode of envs 0 and 1 (seeds 1000, 1001)
    for (int t = 0; t < 200 && (live[0] || live[1]); ++t) {
      env.orca_actions(false, RobotOrcaParams{}, actions.data());
      env.step(actions.data());
      for (int i = 0; i < 2; ++i) {
        if (!live[i]) continue;
        const bool ended = b.terminated[i] || b.truncated[i];
        out.end_steps.push_back(ended ? t : -1);
        // At an episode end the buffers already hold the next episode, whose seed depends on
        // the batch size.
        if (ended) {
          live[i] = false;
          continue;
        }
        out.obs.emplace_back(b.obs.begin() + i * frame, b.obs.begin() + (i + 1) * frame);
        out.state.emplace_back(b.state.begin() + 4 * i, b.state.begin() + 4 * i + 4);
      }
    }
    return out;
  };
  const Run ref = run(2, 1);
  EXPECT_GT(ref.obs.size(), 40u);
  for (auto [num_envs, threads] : {std::pair{3, 2}, std::pair{5, 1}, std::pair{8, 3}}) {
    const Run other = run(num_envs, threads);
    ASSERT_EQ(other.end_steps, ref.end_steps) << num_envs << " envs, " << threads << " threads";
    ASSERT_EQ(other.obs.size(), ref.obs.size());
    for (std::size_t k = 0; k < ref.obs.size(); ++k) {
      ASSERT_EQ(other.obs[k], ref.obs[k]) << num_envs << " envs, record " << k;
      ASSERT_EQ(other.state[k], ref.state[k]);
    }
  }
}
