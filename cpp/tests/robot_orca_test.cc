// The robot's planner (robot_orca.h): the RVO2 property it relies on, and that CrowdEnv's
// obs-orca action is the planner's on what the env exposes (an align test).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "pas/crowd.h"
#include "pas/orca.h"
#include "pas/robot_orca.h"

using namespace pas;

namespace {

using OV = orca::Vector2<double>;

// Agent 0's new velocity among three others whose speed limits and preferred velocities are
// `max_speed` and `pref` times their velocity.
OV robot_velocity_with(double max_speed, double pref) {
  orca::AgentParams<double> p;
  p.radius = 0.46;
  p.max_speed = 2.0;
  orca::Simulator<double> sim(0.25, p);
  sim.add_agent(OV(0.0, 0.0), p, OV(0.8, 0.3));
  sim.set_agent_pref_velocity(0, OV(1.4, 1.4));
  const OV at[] = {{1.2, 0.9}, {0.4, 1.6}, {2.5, -0.3}};
  const OV vel[] = {{-0.7, -0.4}, {0.2, -1.1}, {-1.3, 0.2}};
  for (int k = 0; k < 3; ++k) {
    orca::AgentParams<double> q = p;
    q.radius = 0.31 + 0.05 * k;
    q.max_speed = max_speed;
    sim.add_agent(at[k], q, vel[k]);
    sim.set_agent_pref_velocity(static_cast<std::size_t>(k) + 1, pref * vel[k]);
  }
  sim.do_step();
  return sim.agent_velocity(0);
}

}  // namespace

TEST(RobotOrcaTest, NeighboursSpeedLimitsAndPreferencesDoNotChangeTheRobot) {
  // In RVO2 an agent's new velocity depends on its neighbours' positions, velocities and radii
  // only: the robot side may give people any speed limit (robot_orca.h, OrcaPerson).
  const OV base = robot_velocity_with(1.5, 1.0);
  ASSERT_GT(std::hypot(base.x - 1.4, base.y - 1.4), 0.1) << "the neighbours must matter";
  for (double max_speed : {0.0, 1e-3, 0.5, 2.0, 50.0})
    for (double pref : {0.0, 1.0, -3.0}) {
      const OV v = robot_velocity_with(max_speed, pref);
      EXPECT_EQ(v.x, base.x) << max_speed << " " << pref;
      EXPECT_EQ(v.y, base.y) << max_speed << " " << pref;
    }
}

TEST(RobotOrcaAlignTest, EnvObsOrcaIsThePlannerOnTheDetectionsAndTrackedVelocities) {
  for (Kinematics kin : {Kinematics::kHolonomic, Kinematics::kUnicycle}) {
    EnvParams p;
    p.scenario.kinematics = kin;
    RobotOrcaParams o;
    o.pref_speed = kin == Kinematics::kUnicycle ? 0.5 : 2.0;
    if (kin == Kinematics::kUnicycle) p.scenario.robot_max_speed = 0.5;
    CrowdEnv env(p);
    env.reset(1003);
    int with_people = 0;
    for (int t = 0; t < 40 && env.step_count() == t; ++t) {
      std::vector<OrcaPerson> people;
      for (const Detection& d : env.detections())
        people.push_back({d.disk, env.observed_velocities()[d.id]});
      with_people += !people.empty();
      const RobotOrcaState robot{env.robot_position(), env.robot_velocity(), env.robot_heading(),
                                 env.robot_speed_command()};
      const Vec2 mine = robot_orca_action(o, RobotOrcaBody::of(p.scenario), robot, env.goal(),
                                          true, people);
      const Vec2 a = env.orca_action(false, o);
      ASSERT_EQ(mine, a) << "step " << t;
      env.step(a.x(), a.y());
    }
    EXPECT_GT(with_people, 10);
  }
}

TEST(RobotOrcaTest, BodyValidationNamesTheField) {
  RobotOrcaBody b;
  b.validate();
  b.max_speed = 0.0;
  EXPECT_THROW(
      {
        try {
          b.validate("prior.");
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("prior.robot_max_speed"), std::string::npos);
          throw;
        }
      },
      std::invalid_argument);
  b = RobotOrcaBody();
  b.radius_pad = std::nan("");
  EXPECT_THROW(b.validate(), std::invalid_argument);
}

TEST(RobotOrcaShieldTest, TheActionIsTheVelocityPlannerWithOrcasOwnPreference) {
  // robot_orca_action (holonomic) is robot_orca_velocity with o.pref_speed towards the target,
  // and the env's shield is the velocity planner on obs-orca's inputs.
  EnvParams p;
  RobotOrcaParams o;
  CrowdEnv env(p);
  env.reset(1003);
  int deflected = 0;
  for (int t = 0; t < 40 && env.step_count() == t; ++t) {
    std::vector<OrcaPerson> people;
    for (const Detection& d : env.detections())
      people.push_back({d.disk, env.observed_velocities()[d.id]});
    const RobotOrcaState robot{env.robot_position(), env.robot_velocity(), env.robot_heading(),
                               env.robot_speed_command()};
    const RobotOrcaBody body = RobotOrcaBody::of(p.scenario);
    Vec2 pref = env.goal() - robot.position;
    const double d = pref.norm();
    if (d > 1.0) pref /= d;
    ASSERT_EQ(robot_orca_velocity(o, body, robot, pref * o.pref_speed, people),
              robot_orca_action(o, body, robot, env.goal(), true, people)) << "step " << t;
    // a preference straight at the nearest detection is deflected by the shield
    if (!people.empty()) {
      const Vec2 at = people[0].disk.center - robot.position;
      const Vec2 rush = at.normalized() * 1.5;
      const Vec2 v = env.orca_shield(rush, o);
      ASSERT_EQ(v, robot_orca_velocity(o, body, robot, rush, people));
      deflected += (v - rush).norm() > 1e-6;
    }
    const Vec2 a = env.orca_action(false, o);
    env.step(a.x(), a.y());
  }
  EXPECT_GT(deflected, 5);
}

TEST(RobotOrcaShieldTest, WithNobodyInSightThePreferenceIsKeptWithinTheSpeedLimit) {
  EnvParams p;
  p.scenario.num_humans = 0;
  RobotOrcaParams o;
  CrowdEnv env(p);
  env.reset(1000);
  const Vec2 slow(0.3, -0.2);
  const Vec2 v = env.orca_shield(slow, o);
  EXPECT_NEAR((v - slow).norm(), 0.0, 1e-12);
  const Vec2 fast = env.orca_shield(Vec2(30.0, 40.0), o);
  EXPECT_NEAR(fast.norm(), p.scenario.robot_max_speed, 1e-9);
  EXPECT_NEAR(fast.x() / fast.y(), 0.75, 1e-9);
  EXPECT_EQ(env.orca_shield(Vec2(std::nan(""), 1.0), o), Vec2(0.0, 0.0));
}

TEST(RobotOrcaShieldTest, AUnicycleIsRefused) {
  EnvParams p;
  p.scenario.kinematics = Kinematics::kUnicycle;
  p.scenario.robot_max_speed = 0.5;
  CrowdEnv env(p);
  env.reset(1000);
  EXPECT_THROW(env.orca_shield(Vec2(0.1, 0.0), RobotOrcaParams()), std::invalid_argument);
}

namespace {

// Closest approach [m] within `horizon` [s] of a robot at the origin moving at `v` to a still
// point at `at`.
double closest_approach(const Vec2& v, const Vec2& at, double horizon) {
  const double vv = v.squaredNorm();
  const double t = vv > 0 ? std::clamp(at.dot(v) / vv, 0.0, horizon) : 0.0;
  return (t * v - at).norm();
}

}  // namespace

TEST(RobotOrcaResponsibilityTest, TheWholeShareLeavesAStillPersonsVelocityObstacle) {
  // A person standing in the robot's way does not avoid it. RVO2's half share moves the robot
  // half way out of the velocity obstacle (it would touch the person within the horizon if the
  // person did nothing); responsibility 1 moves it all the way out.
  const RobotOrcaBody body;
  const RobotOrcaState robot{Vec2(0, 0), Vec2(1.0, 0.0), 0.0, 0.0};
  const std::vector<OrcaPerson> person = {{Circle{Vec2(3.0, 0.2), 0.3}, Vec2(0, 0)}};
  RobotOrcaParams o;
  const double combined = 2 * (0.3 + body.radius_pad + o.safety_space);
  ASSERT_EQ(o.responsibility, 0.5);
  const Vec2 half = robot_orca_velocity(o, body, robot, Vec2(1.0, 0.0), person);
  o.responsibility = 1.0;
  const Vec2 whole = robot_orca_velocity(o, body, robot, Vec2(1.0, 0.0), person);
  EXPECT_LT(closest_approach(half, person[0].disk.center, o.time_horizon), combined - 0.05);
  EXPECT_NEAR(closest_approach(whole, person[0].disk.center, o.time_horizon), combined, 1e-6);
  EXPECT_GT(whole.norm(), 0.5);  // it goes round, it does not stop
  o.responsibility = 0.0;  // the person would take it all: the robot keeps its preference
  EXPECT_NEAR((robot_orca_velocity(o, body, robot, Vec2(1.0, 0.0), person) - Vec2(1.0, 0.0))
                  .norm(), 0.0, 1e-12);
}

TEST(RobotOrcaResponsibilityTest, AShareOutsideZeroToOneIsRefused) {
  RobotOrcaParams o;
  for (double bad : {-0.1, 1.5, std::nan("")}) {
    o.responsibility = bad;
    try {
      o.validate();
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("robot_orca.responsibility"), std::string::npos)
          << e.what();
    }
    orca::AgentParams<double> p;
    p.responsibility = bad;
    orca::Simulator<double> sim(0.25, orca::AgentParams<double>());
    EXPECT_THROW(sim.add_agent(OV(0.0, 0.0), p, OV(0.0, 0.0)), std::invalid_argument);
  }
}
