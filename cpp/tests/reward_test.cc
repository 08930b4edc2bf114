// Reward and episode end on constructed scenes, one test per branch (SPEC section 2).
//
// The expected values are written from SPEC's formulas with its constants, not read from
// ScenarioParams: a changed reward constant or default makes these tests fail.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "pas/crowd.h"

using namespace pas;

namespace {

// SPEC section 2.
constexpr double kSuccessReward = 10.0;
constexpr double kCollisionPenalty = -5.0;
constexpr double kDiscomfortDist = 0.25;    // [m] surface gap
constexpr double kDiscomfortSlope = 2.5;    // reward = 2.5 (d_min - 0.25)
constexpr double kProgressFactor = 2.0;     // reward = 2 (d_goal(t-1) - d_goal(t))
constexpr int kMaxSteps = 200;              // 50 s at 0.25 s
constexpr double kRobotRadius = 0.3;
constexpr double kDt = 0.25;
// The Turtlebot variant's penalties (TURTLEBOT_OVERRIDES, upstream values).
constexpr double kSpinPenalty = 2.0;   // reward -= 2 dtheta^2
constexpr double kBackPenalty = 2.0;   // reward -= 2 |v| when v < 0

EnvParams params_with_humans(int num_humans) {
  EnvParams p;
  p.scenario.num_humans = num_humans;
  p.laser.num_beams = 360;  // the sensors play no part here; keep the scenes cheap
  p.grid.size = 16;
  return p;
}

EnvParams unicycle_params(double spin_penalty, double back_penalty) {
  EnvParams p = params_with_humans(0);
  p.scenario.kinematics = Kinematics::kUnicycle;
  p.scenario.robot_max_speed = 0.5;
  p.scenario.spin_penalty = spin_penalty;
  p.scenario.back_penalty = back_penalty;
  return p;
}

// A human of radius r standing still at c (its goal is where it stands).
Scene robot_and_standing_humans(Vec2 robot, Vec2 velocity, const std::vector<Circle>& humans) {
  Scene s;
  s.robot_position = robot;
  s.robot_velocity = velocity;
  s.humans = humans;
  for (const Circle& h : humans) s.human_goals.push_back(h.center);
  return s;
}

double gap(const Vec2& robot, const Circle& human) {
  return (human.center - robot).norm() - human.radius - kRobotRadius;
}

}  // namespace

TEST(RewardTest, ReachingTheGoalPaysTheSuccessRewardAndTerminates) {
  CrowdEnv e(params_with_humans(0));
  // At 1 m/s towards the goal from 0.5 m: 0.25 m from the goal after the step (< radius 0.3).
  e.set_scene(robot_and_standing_humans({0.5, 0.0}, {-1.0, 0.0}, {}));
  const StepResult r = e.step(-1.0, 0.0);
  EXPECT_EQ(e.robot_position(), Vec2(0.25, 0.0));
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.code, kInfoSuccess);
  EXPECT_EQ(r.reward, static_cast<float>(kSuccessReward));
}

TEST(RewardTest, StoppingJustOutsideTheGoalRadiusIsNoSuccess) {
  CrowdEnv e(params_with_humans(0));
  e.set_scene(robot_and_standing_humans({0.55, 0.0}, {-1.0, 0.0}, {}));
  const StepResult r = e.step(-1.0, 0.0);  // ends 0.30 m from the goal: not < radius
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.code, kInfoNothing);
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * (0.55 - 0.3));
}

TEST(RewardTest, OverlappingAHumanPaysTheCollisionPenaltyAndTerminates) {
  CrowdEnv e(params_with_humans(1));
  const Circle human{{2.0, 0.0}, 0.3};
  e.set_scene(robot_and_standing_humans({1.5, 0.0}, {0.0, 0.0}, {human}));
  const StepResult r = e.step(0.0, 0.0);
  ASSERT_EQ(e.humans()[0].center, human.center);  // a human at its goal stands still
  EXPECT_LT(gap(e.robot_position(), human), 0.0);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.code, kInfoCollision);
  EXPECT_EQ(r.reward, static_cast<float>(kCollisionPenalty));
  EXPECT_FLOAT_EQ(r.min_dist, gap(e.robot_position(), human));
}

TEST(RewardTest, DiscomfortReplacesTheProgressReward) {
  CrowdEnv e(params_with_humans(1));
  // The robot moves 0.25 m towards the goal (progress would pay 0.5) and ends 0.15 m from the
  // surface of a human: discomfort pays 2.5 (0.15 - 0.25) instead.
  const Circle human{{1.25, 0.75}, 0.3};
  e.set_scene(robot_and_standing_humans({1.5, 0.0}, {-1.0, 0.0}, {human}));
  const StepResult r = e.step(-1.0, 0.0);
  ASSERT_EQ(e.robot_position(), Vec2(1.25, 0.0));
  const double d = gap(e.robot_position(), human);
  ASSERT_NEAR(d, 0.15, 1e-12);
  EXPECT_FALSE(r.terminated || r.truncated);
  EXPECT_EQ(r.code, kInfoDiscomfort);
  EXPECT_FLOAT_EQ(r.reward, kDiscomfortSlope * (d - kDiscomfortDist));
  EXPECT_EQ(e.stats().discomfort_steps, 1);
}

TEST(RewardTest, AGapAtTheDiscomfortDistanceIsComfortable) {
  CrowdEnv e(params_with_humans(1));
  // Gap 0.3 m after the step (0.05 m beyond the discomfort distance): progress only.
  const Circle human{{1.25, 0.9}, 0.3};
  e.set_scene(robot_and_standing_humans({1.5, 0.0}, {-1.0, 0.0}, {human}));
  const StepResult r = e.step(-1.0, 0.0);
  ASSERT_NEAR(gap(e.robot_position(), human), 0.3, 1e-12);
  EXPECT_EQ(r.code, kInfoNothing);
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * 0.25);
  EXPECT_EQ(e.stats().discomfort_steps, 0);
}

TEST(RewardTest, ProgressPaysTwiceTheDecreaseOfTheGoalDistance) {
  CrowdEnv e(params_with_humans(0));
  e.set_scene(robot_and_standing_humans({3.0, 4.0}, {0.0, 0.0}, {}));
  // Towards the goal, 1 m/s^2 limit: v = 0.25 m/s along -(0.6, 0.8), 0.0625 m closer.
  StepResult r = e.step(-0.6, -0.8);
  const double d1 = e.robot_position().norm();
  ASSERT_NEAR(d1, 5.0 - 0.0625, 1e-12);
  EXPECT_EQ(r.code, kInfoNothing);
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * (5.0 - d1));
  // Away from the goal at 1 m/s: 0.25 m farther, the same term is negative.
  e.set_scene(robot_and_standing_humans({3.0, 4.0}, {0.6, 0.8}, {}));
  r = e.step(0.6, 0.8);
  const double d2 = e.robot_position().norm();
  ASSERT_NEAR(d2, 5.25, 1e-12);
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * (5.0 - d2));
}

TEST(RewardTest, TheStepLimitTruncatesWithoutTerminating) {
  CrowdEnv e(params_with_humans(0));
  e.set_scene(robot_and_standing_humans({3.0, 0.0}, {0.0, 0.0}, {}));
  for (int t = 1; t < kMaxSteps; ++t) {
    const StepResult r = e.step(0.0, 0.0);
    ASSERT_FALSE(r.terminated || r.truncated) << "step " << t;
  }
  const StepResult r = e.step(0.0, 0.0);
  EXPECT_EQ(e.step_count(), kMaxSteps);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.code, kInfoTimeout);
  EXPECT_EQ(r.reward, 0.0f);  // standing still: no progress
}

TEST(RewardTest, TheUnicyclePenalisesTurningBySpinPenaltyTimesDthetaSquared) {
  CrowdEnv e(unicycle_params(kSpinPenalty, kBackPenalty));
  Scene s;
  s.robot_position = {3.0, 0.0};
  s.robot_heading = kPi;
  e.set_scene(s);
  // Turning on the spot (v stays 0): no progress, only the spin penalty; dtheta is clipped to
  // the 0.25 rad limit.
  StepResult r = e.step(0.0, 0.25);
  ASSERT_EQ(e.robot_position(), Vec2(3.0, 0.0));
  EXPECT_EQ(r.code, kInfoNothing);
  EXPECT_FLOAT_EQ(r.reward, -kSpinPenalty * 0.25 * 0.25);
  r = e.step(0.0, -0.1);
  EXPECT_FLOAT_EQ(r.reward, -kSpinPenalty * 0.1 * 0.1);
}

TEST(RewardTest, TheUnicyclePenalisesReversingByBackPenaltyTimesSpeed) {
  CrowdEnv e(unicycle_params(kSpinPenalty, kBackPenalty));
  Scene s;
  s.robot_position = {3.0, 0.0};
  s.robot_heading = 0.0;  // facing away from the goal: reversing approaches it
  s.robot_speed = -0.2;
  e.set_scene(s);
  StepResult r = e.step(0.0, 0.0);
  const double x1 = 3.0 + (-0.2 * kDt);
  ASSERT_NEAR(e.robot_position().x(), x1, 1e-12);
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * (3.0 - x1) - kBackPenalty * 0.2);
  // Forward motion is not penalised: v = -0.2 + 0.1 + 0.1 = 0 then 0.1 > 0.
  e.step(0.1, 0.0);
  e.step(0.1, 0.0);
  const double x_before = e.robot_position().x();
  r = e.step(0.1, 0.0);
  ASSERT_GT(e.robot_speed_command(), 0.0);
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * (x_before - e.robot_position().x()));
}

TEST(RewardTest, TheUnicycleByDefaultHasNoSpinOrReversePenalty) {
  EnvParams p = unicycle_params(0.0, 0.0);
  p.scenario = ScenarioParams{};  // the defaults
  p.scenario.num_humans = 0;
  p.scenario.kinematics = Kinematics::kUnicycle;
  CrowdEnv e(p);
  Scene s;
  s.robot_position = {3.0, 0.0};
  s.robot_speed = -0.2;
  e.set_scene(s);
  const StepResult r = e.step(0.0, 0.25);  // reversing while turning
  const double d1 = e.robot_position().norm();
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * (3.0 - d1));
}

TEST(RewardTest, AHumanPassingThroughTheRobotWithinOneStepIsASweptCollisionOnly) {
  // A 1 s step: the robot (2 m/s) and a human (1 m/s) cross each other's path completely, so
  // the bodies overlap during the step but are 0.9 m apart at both ends.
  EnvParams p = params_with_humans(1);
  p.scenario.time_step = 1.0;
  p.scenario.human_speed_min = p.scenario.human_speed_max = 1.0;
  CrowdEnv e(p);
  Scene s;
  s.robot_position = {-1.5, 3.0};
  s.robot_velocity = {2.0, 0.0};
  s.humans = {Circle{{0.0, 3.0}, 0.3}};
  s.human_goals = {Vec2(-10.0, 3.0)};
  e.set_scene(s);
  const StepResult r = e.step(2.0, 0.0);
  ASSERT_NEAR((e.robot_position() - Vec2(0.5, 3.0)).norm(), 0.0, 1e-12);
  ASSERT_NEAR((e.humans()[0].center - Vec2(-1.0, 3.0)).norm(), 0.0, 1e-9);
  const double d = gap(e.robot_position(), e.humans()[0]);
  ASSERT_NEAR(d, 0.9, 1e-9);
  EXPECT_TRUE(r.swept_collision);
  EXPECT_TRUE(e.stats().swept_collision);
  EXPECT_FALSE(r.terminated || r.truncated);  // SPEC: the swept test is a metric, not an end
  EXPECT_EQ(r.code, kInfoNothing);
  EXPECT_FLOAT_EQ(r.reward, kProgressFactor * (std::hypot(1.5, 3.0) - std::hypot(0.5, 3.0)));
}

TEST(RewardTest, PassingBesideAHumanIsNoSweptCollision) {
  EnvParams p = params_with_humans(1);
  p.scenario.time_step = 1.0;
  CrowdEnv e(p);
  // The same crossing 0.65 m to the side: the closest approach leaves a 0.05 m gap.
  e.set_scene(robot_and_standing_humans({-1.0, 3.0}, {2.0, 0.0}, {Circle{{0.0, 3.65}, 0.3}}));
  const StepResult r = e.step(2.0, 0.0);
  EXPECT_FALSE(r.swept_collision);
  EXPECT_FALSE(e.stats().swept_collision);
}

TEST(RewardOrderTest, CollisionWinsOverReachingTheGoalInTheSameStep) {
  CrowdEnv e(params_with_humans(1));
  // Inside the goal radius (0.1 m) and overlapping a human: judged a collision.
  e.set_scene(robot_and_standing_humans({0.1, 0.0}, {0.0, 0.0}, {Circle{{0.5, 0.0}, 0.3}}));
  const StepResult r = e.step(0.0, 0.0);
  ASSERT_LT(e.robot_position().norm(), kRobotRadius);
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(r.code, kInfoCollision);
  EXPECT_EQ(r.reward, static_cast<float>(kCollisionPenalty));
}

TEST(RewardOrderTest, SuccessOnTheLastStepTerminatesAndIsNotATimeout) {
  CrowdEnv e(params_with_humans(0));
  // 0.35 m from the goal (outside its 0.3 m radius) until the last step, which brings the
  // robot 0.0625 m closer.
  e.set_scene(robot_and_standing_humans({0.35, 0.0}, {0.0, 0.0}, {}));
  for (int t = 1; t < kMaxSteps; ++t) ASSERT_FALSE(e.step(0.0, 0.0).truncated) << "step " << t;
  const StepResult r = e.step(-1.0, 0.0);
  ASSERT_EQ(e.step_count(), kMaxSteps);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.code, kInfoSuccess);
  EXPECT_EQ(r.reward, static_cast<float>(kSuccessReward));
}

TEST(RewardOrderTest, DiscomfortOnTheLastStepIsPaidAndTruncates) {
  EnvParams p = params_with_humans(1);
  p.scenario.human_speed_min = p.scenario.human_speed_max = 0.0;  // stays put for 200 steps
  CrowdEnv e(p);
  const Circle human{{3.0, 0.75}, 0.3};
  e.set_scene(robot_and_standing_humans({3.0, 0.0}, {0.0, 0.0}, {human}));
  StepResult r;
  for (int t = 1; t <= kMaxSteps; ++t) r = e.step(0.0, 0.0);
  const double d = gap(e.robot_position(), human);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.code, kInfoTimeout);  // the episode end is reported over the discomfort
  EXPECT_FLOAT_EQ(r.reward, kDiscomfortSlope * (d - kDiscomfortDist));
  EXPECT_EQ(e.stats().discomfort_steps, kMaxSteps);
}
