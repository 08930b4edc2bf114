// Crowd scenario: determinism, spawn rules, limits, reward and episode ends.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "batch_buffers.h"
#include "pas/batch_env.h"
#include "pas/crowd.h"

using namespace pas;

TEST(CrowdDeterministicTest, SameSeedSameEpisode) {
  EnvParams p;
  CrowdEnv a(p), b(p);
  a.reset(1234);
  b.reset(1234);
  for (int t = 0; t < 60; ++t) {
    a.step(1.0, -0.5);
    b.step(1.0, -0.5);
    ASSERT_EQ(a.robot_position(), b.robot_position());
    for (int h = 0; h < a.num_humans(); ++h) ASSERT_EQ(a.humans()[h].center, b.humans()[h].center);
  }
  std::vector<std::uint8_t> sa(4 * 10000), sb(4 * 10000);
  a.copy_obs_stack(sa.data());
  b.copy_obs_stack(sb.data());
  EXPECT_EQ(sa, sb);
  CrowdEnv c(p);
  c.reset(1235);
  EXPECT_NE(c.robot_position(), CrowdEnv(p).robot_position());
}

TEST(CrowdTest, SpawnRulesHold) {
  EnvParams p;
  CrowdEnv e(p);
  for (std::uint64_t seed = 0; seed < 300; ++seed) {
    e.reset(seed);
    EXPECT_GE(e.robot_position().norm(), 6.0);
    EXPECT_LE(e.robot_position().cwiseAbs().maxCoeff(), 5.0);
    EXPECT_EQ(e.robot_velocity().norm(), 0.0);
    for (int i = 0; i < e.num_humans(); ++i) {
      const Circle& h = e.humans()[i];
      EXPECT_GE(h.radius, 0.3);
      EXPECT_LT(h.radius, 0.4);
      EXPECT_GE((h.center - e.robot_position()).norm(), h.radius + 0.3 + 0.25);
      for (int j = 0; j < i; ++j)
        EXPECT_GE((h.center - e.humans()[j].center).norm(), h.radius + e.humans()[j].radius + 0.25);
    }
  }
}

TEST(CrowdTest, HolonomicLimits) {
  EnvParams p;
  CrowdEnv e(p);
  e.reset(5);
  Vec2 v_prev = e.robot_velocity();
  for (int t = 0; t < 30; ++t) {
    e.step(100.0 * std::cos(t), 100.0 * std::sin(t));
    const Vec2 v = e.robot_velocity();
    EXPECT_LE((v - v_prev).norm(), 0.25 + 1e-12);
    EXPECT_LE(v.norm(), 2.0 + 1e-12);
    v_prev = v;
    if (e.step_count() == 0) break;
  }
}

TEST(CrowdTest, UnicycleLimits) {
  EnvParams p;
  p.scenario.kinematics = Kinematics::kUnicycle;
  p.scenario.robot_max_speed = 0.5;
  CrowdEnv e(p);
  e.reset(9);
  double v_prev = 0.0;
  for (int t = 0; t < 20; ++t) {
    const double th = e.robot_heading();
    e.step(1.0, 1.0);
    EXPECT_LE(std::abs(e.robot_speed_command() - v_prev), 0.1 + 1e-12);
    EXPECT_LE(std::abs(e.robot_speed_command()), 0.5 + 1e-12);
    const double dth = std::remainder(e.robot_heading() - th, 2 * 3.141592653589793);
    EXPECT_NEAR(dth, 0.25, 1e-9);
    v_prev = e.robot_speed_command();
  }
}

TEST(CrowdTest, StandingStillTimesOutAsTruncation) {
  EnvParams p;
  p.scenario.num_humans = 0;
  CrowdEnv e(p);
  e.reset(3);
  StepResult r;
  for (int t = 0; t < 200; ++t) {
    r = e.step(0.0, 0.0);
    if (t < 199) ASSERT_FALSE(r.truncated || r.terminated);
  }
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.code, kInfoTimeout);
}

TEST(CrowdTest, DrivingToTheGoalSucceedsWithProgressReward) {
  EnvParams p;
  p.scenario.num_humans = 0;
  CrowdEnv e(p);
  e.reset(11);
  double total = 0.0;
  const double d0 = e.robot_position().norm();
  StepResult r;
  for (int t = 0; t < 200; ++t) {
    const Vec2 to_goal = -e.robot_position();
    const double d = to_goal.norm();
    const Vec2 a = to_goal / d * std::min(2.0, d / 0.25);
    const double before = e.robot_position().norm();
    r = e.step(a.x(), a.y());
    if (r.terminated) break;
    EXPECT_NEAR(r.reward, 2.0 * (before - e.robot_position().norm()), 1e-5);
    total += r.reward;
  }
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(r.code, kInfoSuccess);
  EXPECT_FLOAT_EQ(r.reward, 10.0f);
  EXPECT_NEAR(total, 2.0 * (d0 - 0.3), 0.6);
}

TEST(CrowdTest, OrcaRobotMostlySucceeds) {
  EnvParams p;
  BatchEnv env(20, p, 1000, 1);
  std::vector<float> actions(40);
  int done = 0, success = 0;
  // Each env plays one episode; count outcomes over the first episode of every env.
  std::vector<int> finished(20, 0);
  for (int t = 0; t < 200 && done < 20; ++t) {
    env.orca_actions(true, RobotOrcaParams{}, actions.data());
    for (int i = 0; i < 20; ++i) {
      if (finished[i]) continue;
      const StepResult r = env.env(i).step(actions[2 * i], actions[2 * i + 1]);
      if (r.terminated || r.truncated) {
        finished[i] = 1;
        ++done;
        success += r.code == kInfoSuccess;
      }
    }
  }
  EXPECT_EQ(done, 20);
  EXPECT_GE(success, 14);
}

TEST(CrowdTest, InvalidParametersThrowNamingThem) {
  EnvParams p;
  p.scenario.time_step = 0.0;
  try {
    CrowdEnv e(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("time_step"), std::string::npos);
  }
  p = EnvParams{};
  p.scenario.robot_radius = std::nan("");
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
  p = EnvParams{};
  p.grid.resolution = -0.1;
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
  p = EnvParams{};
  p.scenario.spin_penalty = -0.1;  // would reward spinning
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
  p = EnvParams{};
  p.scenario.back_penalty = -0.1;
  EXPECT_THROW(CrowdEnv{p}, std::invalid_argument);
}

TEST(CrowdTest, NonFiniteActionsAreTreatedAsZero) {
  EnvParams p;
  CrowdEnv e(p);
  e.reset(2);
  e.step(std::nan(""), 1.0);
  e.step(INFINITY, -INFINITY);
  EXPECT_TRUE(e.robot_position().allFinite());
  EXPECT_EQ(e.robot_velocity().norm(), 0.0);
}

TEST(BatchEnvTest, ThreadsGiveTheSameResult) {
  EnvParams p;
  BatchEnv one(8, p, 2000, 1), two(8, p, 2000, 2);
  test_support::RequiredBuffers b1(one), b2(two);
  std::vector<float> a(16);
  for (int t = 0; t < 100; ++t) {
    for (int k = 0; k < 16; ++k) a[k] = static_cast<float>(std::sin(0.37 * t + k));
    one.step(a.data());
    two.step(a.data());
    ASSERT_EQ(b1.obs, b2.obs);
    ASSERT_EQ(b1.state, b2.state);
    ASSERT_EQ(b1.reward, b2.reward);
  }
}
