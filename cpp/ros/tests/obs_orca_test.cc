// obs-orca on the robot side (ObsOrca: the tracker's velocities, person_radius disks, the core's
// planner) against the core env's own obs-orca (CrowdEnv::orca_action(false, ...)) on simulated
// streams (an align test): the paper's holonomic robot among humans of one radius (0.35 m, the
// driver's person_radius) and the Turtlebot's unicycle (humans 0.3 m, configs/turtlebot.yaml),
// each driven by obs-orca through 40 test episodes, with the paper's tracker and with the
// filtered one (env.tracker). The detections the driver would get are the env's (its detector's),
// centres only and in the env's order, one observation per step. Wherever the tracker's
// association is the simulator's identities the velocities and the actions must be equal bit for
// bit; the steps where it is not are counted and printed, and must be rare.
#include "pas_ros/obs_orca.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <vector>

#include "pas/crowd.h"

namespace {

struct StreamCounts {
  int steps = 0, with_people = 0, misassociated = 0;
  int matched = 0;  // detections with a velocity (seen the step before, by the simulator)
  double worst_misassociated = 0.0;  // largest |action difference| on those steps
};

// Plays `episodes` test episodes under the env's obs-orca; ObsOrca beside it on every step.
// The env's tracker (env_params.tracker) is the robot side's too.
StreamCounts play(const pas::EnvParams& env_params, const pas::RobotOrcaParams& orca,
                  double person_radius, int episodes, double gate = 0.75) {
  pas_ros::ObsOrcaParams p;
  p.tracker_gate = gate;
  p.tracker = env_params.tracker;
  const int max_gap = env_params.tracker.max_gap;
  const bool memory = max_gap > 1 || env_params.tracker.alpha != 1.0;
  p.orca = orca;
  p.body = pas::RobotOrcaBody::of(env_params.scenario);
  p.person_radius = person_radius;
  pas_ros::ObsOrca robot_side(p);
  pas::CrowdEnv env(env_params);
  StreamCounts n;
  const double dt = env_params.scenario.time_step;
  for (int e = 0; e < episodes; ++e) {
    env.reset(1000 + e);
    robot_side.reset();
    // The robot's track list (PersonTracker::tracks()) as the simulator's identities would make
    // it: per entry the human (-1: a phantom) and the step of its newest detection.
    std::vector<int> prev_ids, prev_steps;
    bool diverged = false;
    for (int t = 0; t < env_params.scenario.max_steps; ++t) {
      std::vector<pas::Vec2> centres;
      std::vector<int> ids, expected, steps;
      std::vector<char> continued(prev_ids.size(), 0);
      for (const pas::Detection& d : env.detections()) {
        centres.push_back(d.disk.center);
        ids.push_back(d.id);
        steps.push_back(t);
        // The simulator's tracker: a human with a track within max_gap continues it, a phantom
        // never.
        const auto at = std::find(prev_ids.begin(), prev_ids.end(), d.id);
        const int i = static_cast<int>(at - prev_ids.begin());
        const bool cont = d.id >= 0 && at != prev_ids.end() && t - prev_steps[i] <= max_gap;
        expected.push_back(cont ? i : -1);
        if (cont) continued[i] = 1;
        n.matched += cont;
      }
      const std::size_t detected = ids.size();
      for (std::size_t i = 0; i < prev_ids.size(); ++i)  // tracks kept for a later detection
        if (!continued[i] && t + 1 - prev_steps[i] <= max_gap &&
            std::find(ids.begin(), ids.begin() + detected, prev_ids[i]) == ids.begin() + detected) {
          ids.push_back(prev_ids[i]);
          steps.push_back(prev_steps[i]);
        }
      const pas::RobotOrcaState state{env.robot_position(), env.robot_velocity(),
                                      env.robot_heading(), env.robot_speed_command()};
      const pas::Vec2 mine = robot_side.action(state, env.goal(), centres, t * dt);
      const pas::Vec2 core = env.orca_action(false, orca);
      ++n.steps;
      n.with_people += !centres.empty();
      // A filtered track remembers its history: after one step of another association its
      // state is no longer the simulator's, so the rest of the episode is not compared.
      diverged = diverged || (memory && robot_side.tracker().matches() != expected);
      if (!diverged && robot_side.tracker().matches() == expected) {
        EXPECT_EQ(mine, core) << "seed " << 1000 + e << " step " << t;
        // The velocities themselves are the simulator's tracker's (a phantom's: zero).
        for (std::size_t j = 0; j < detected; ++j)
          EXPECT_EQ(robot_side.tracker().velocities()[j],
                    ids[j] >= 0 ? env.observed_velocities()[ids[j]] : pas::Vec2(0, 0))
              << "seed " << 1000 + e << " step " << t << " detection " << j;
      } else {
        ++n.misassociated;
        n.worst_misassociated = std::max(n.worst_misassociated, (mine - core).norm());
      }
      prev_ids = ids;
      prev_steps = steps;
      const pas::StepResult r = env.step(core.x(), core.y());
      if (r.terminated || r.truncated) break;
    }
  }
  return n;
}

// configs/turtlebot.yaml's env.
pas::EnvParams turtlebot_env() {
  pas::EnvParams p;
  pas::ScenarioParams& s = p.scenario;
  s.kinematics = pas::Kinematics::kUnicycle;
  s.robot_max_speed = 0.5;
  s.num_humans = 4;
  s.human_radius_min = s.human_radius_max = 0.3;
  s.human_speed_min = s.human_speed_max = 0.5;
  s.orca_safety_space = 0.25;
  return p;
}

void report(const char* name, const StreamCounts& n) {
  std::printf("[ parity   ] %s: %d steps (%d with people, %d detections tracked), association "
              "differs on %d (%.2f%%), largest action difference there %.3g\n",
              name, n.steps, n.with_people, n.matched, n.misassociated,
              100.0 * n.misassociated / n.steps, n.worst_misassociated);
}

}  // namespace

TEST(ObsOrcaAlignTest, HolonomicPaperRobotEqualsTheCoreWhereAssociated) {
  pas::EnvParams p;
  p.scenario.human_radius_min = p.scenario.human_radius_max = 0.35;
  pas::RobotOrcaParams orca;  // the config's defaults (pref_speed 2 m/s)
  const StreamCounts n = play(p, orca, 0.35, 40);
  report("holonomic", n);
  EXPECT_GT(n.with_people, n.steps / 2);
  EXPECT_LT(n.misassociated, n.steps / 50);
}

TEST(ObsOrcaAlignTest, TurtlebotUnicycleEqualsTheCoreWhereAssociated) {
  const pas::EnvParams p = turtlebot_env();
  const StreamCounts n = play(p, pas_ros::ObsOrcaParams::turtlebot_orca(), 0.3, 40);
  report("unicycle", n);
  EXPECT_GT(n.with_people, n.steps / 2);
  EXPECT_LT(n.misassociated, n.steps / 50);
}

TEST(ObsOrcaAlignTest, CrowdedHolonomicCountsTheMisassociations) {
  // 20 humans on the 4 m circle at up to 1.5 m/s: people pass close and fast, which is where a
  // nearest-neighbour association can swap identities.
  pas::EnvParams p;
  p.scenario.num_humans = 20;
  p.scenario.human_radius_min = p.scenario.human_radius_max = 0.35;
  const StreamCounts n = play(p, pas::RobotOrcaParams(), 0.35, 100);
  report("holonomic, 20 humans", n);
  EXPECT_LT(n.misassociated, n.steps / 20);
  // The negative control: a gate shorter than most steps loses the tracks, and the comparison
  // sees it (the actions differ).
  const StreamCounts blind = play(p, pas::RobotOrcaParams(), 0.35, 10, 0.05);
  report("holonomic, 20 humans, gate 0.05 m", blind);
  EXPECT_GT(blind.misassociated, blind.steps / 2);
  EXPECT_GT(blind.worst_misassociated, 0.1);
}

TEST(ObsOrcaAlignTest, FaultyDetectorCountsTheMisassociations) {
  // configs/robust.yaml's worst detector: 20 % missed, 0.1 m noise, 0.5 phantoms per scan (of
  // the average human's size, 0.35 m here), one scan late. A miss breaks a track in both
  // trackers alike; a phantom near where a missed person was is matched by the robot's tracker
  // and never by the simulator's.
  pas::EnvParams p;
  p.scenario.human_radius_min = p.scenario.human_radius_max = 0.35;
  p.detector.miss_prob = 0.2;
  p.detector.position_noise = 0.1;
  p.detector.false_positives = 0.5;
  p.detector.latency_steps = 1;
  const StreamCounts n = play(p, pas::RobotOrcaParams(), 0.35, 100);
  report("holonomic, faulty detector", n);
  EXPECT_LT(n.misassociated, n.steps / 10);
}

TEST(ObsOrcaAlignTest, TurtlebotWithTheFilteredTrackerUnderFaultsEqualsTheCoreWhereAssociated) {
  // The shipped Turtlebot policy's tracker (env.tracker: alpha 0.5, tracks kept over gaps of up
  // to 4 steps) under the second fault level of docs/results/faults/ (10 % missed, 0.05 m of
  // noise): the tracks bridge the misses, and the filtered velocities must be the core's.
  pas::EnvParams p = turtlebot_env();
  p.detector.miss_prob = 0.1;
  p.detector.position_noise = 0.05;
  p.tracker.alpha = 0.5;
  p.tracker.max_gap = 4;
  const StreamCounts n = play(p, pas_ros::ObsOrcaParams::turtlebot_orca(), 0.3, 40);
  report("unicycle, filtered tracker, 10 % missed, 0.05 m noise", n);
  EXPECT_GT(n.with_people, n.steps / 2);
  EXPECT_LT(n.misassociated, n.steps / 50);
  // The negative control: the robot side with the default tracker differs from the core's.
  pas::EnvParams plain = p;
  plain.tracker = pas::TrackerParams();
  pas_ros::ObsOrcaParams q;
  q.orca = pas_ros::ObsOrcaParams::turtlebot_orca();
  q.body = pas::RobotOrcaBody::of(p.scenario);
  q.person_radius = 0.3;
  pas_ros::ObsOrca robot_side(q);
  pas::CrowdEnv env(p);
  env.reset(1000);
  int differ = 0;
  for (int t = 0; t < 60 && env.step_count() == t; ++t) {
    std::vector<pas::Vec2> centres;
    for (const pas::Detection& d : env.detections()) centres.push_back(d.disk.center);
    const pas::RobotOrcaState st{env.robot_position(), env.robot_velocity(), env.robot_heading(),
                                 env.robot_speed_command()};
    const pas::Vec2 core = env.orca_action(false, q.orca);
    differ += robot_side.action(st, env.goal(), centres, t * 0.25) != core;
    env.step(core.x(), core.y());
  }
  EXPECT_GT(differ, 5);
}

TEST(ObsOrca, ParametersAreCheckedWithTheDriversNames) {
  pas_ros::ObsOrcaParams p;
  p.validate();
  p.orca.time_horizon = 0.0;
  try {
    pas_ros::ObsOrca bad(p);
    FAIL() << "accepted time_horizon 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robot_orca_time_horizon"), std::string::npos);
  }
  p = pas_ros::ObsOrcaParams();
  p.person_radius = -0.1;
  EXPECT_THROW(pas_ros::ObsOrca{p}, std::invalid_argument);
  p = pas_ros::ObsOrcaParams();
  p.tracker_gate = 0.0;
  EXPECT_THROW(pas_ros::ObsOrca{p}, std::invalid_argument);
  for (double alpha : {0.0, 1.5}) {
    p = pas_ros::ObsOrcaParams();
    p.tracker.alpha = alpha;
    try {
      pas_ros::ObsOrca bad(p);
      FAIL() << "accepted tracker alpha " << alpha;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("tracker_alpha"), std::string::npos) << e.what();
    }
  }
  p = pas_ros::ObsOrcaParams();
  p.tracker.max_gap = 0;
  EXPECT_THROW(pas_ros::ObsOrca{p}, std::invalid_argument);
}

// The obs-orca shield on the robot side (ObsOrca::shield: model.shield) against the core env's
// (CrowdEnv::orca_shield, then CrowdEnv::step's limits): a policy that rushes at the goal at
// 1.5 m/s, shielded, drives 20 test episodes of the paper's holonomic robot among humans of the
// driver's person_radius. Where the association is the simulator's, the velocity the robot side
// sends is the velocity the env moved the robot with, bit for bit.
TEST(ObsOrcaShieldTest, TheShieldedVelocityIsTheCoresWhereAssociated) {
  // RVO2's half share of each avoidance and the whole one (robot_orca.responsibility).
  for (const double share : {0.5, 1.0}) {
    pas::EnvParams p;
    p.scenario.human_radius_min = p.scenario.human_radius_max = 0.35;
    pas::RobotOrcaParams orca;
    orca.responsibility = share;
    pas_ros::ObsOrcaParams q;
    q.orca = orca;
    q.body = pas::RobotOrcaBody::of(p.scenario);
    q.person_radius = 0.35;
    q.robot_max_accel = p.scenario.robot_max_accel;
    pas_ros::ObsOrca robot_side(q);
    pas::CrowdEnv env(p);
    int steps = 0, equal = 0, turned = 0, collisions = 0;
    for (int e = 0; e < 20; ++e) {
      env.reset(1000 + e);
      robot_side.reset();
      for (int t = 0; t < p.scenario.max_steps; ++t) {
        std::vector<pas::Vec2> centres;
        for (const pas::Detection& d : env.detections()) centres.push_back(d.disk.center);
        const pas::RobotOrcaState state{env.robot_position(), env.robot_velocity(),
                                        env.robot_heading(), env.robot_speed_command()};
        robot_side.action(state, env.goal(), centres, t * p.scenario.time_step, t + 1);
        const pas::Vec2 rush = (env.goal() - env.robot_position()).normalized() * 1.5;
        const std::optional<pas::Vec2> mine = robot_side.shield(t + 1, rush);
        ASSERT_TRUE(mine.has_value());
        const pas::Vec2 core = env.orca_shield(rush, orca);
        turned += (core - rush).norm() > 1e-6;
        const pas::StepResult r = env.step(core.x(), core.y());
        ++steps;
        equal += *mine == env.robot_velocity();
        if (r.terminated || r.truncated) {
          collisions += r.code == pas::kInfoCollision;
          break;
        }
      }
    }
    std::printf("[ parity   ] shield, responsibility %.1f: %d steps, %d equal to the core's, %d "
                "turned by the shield, %d collisions in 20 episodes\n", share, steps, equal,
                turned, collisions);
    EXPECT_GT(turned, steps / 10);
    EXPECT_GT(equal, steps * 95 / 100);
    // What the shield holds: the last kScenesKept observations of this episode only.
    EXPECT_TRUE(robot_side.shield(1, pas::Vec2(1.0, 0.0)) == std::nullopt);
    robot_side.reset();
    EXPECT_TRUE(robot_side.shield(steps, pas::Vec2(1.0, 0.0)) == std::nullopt);
  }
}

TEST(ObsOrcaShieldTest, ANonFinitePreferenceIsAStandstillPreference) {
  pas_ros::ObsOrcaParams q;
  q.body.kinematics = pas::Kinematics::kHolonomic;
  q.body.max_speed = 2.0;
  pas_ros::ObsOrca robot_side(q);
  const pas::RobotOrcaState at_rest{pas::Vec2(0, 0), pas::Vec2(0.4, 0), 0.0, 0.0};
  robot_side.action(at_rest, pas::Vec2(5, 0), {}, 0.0, 7);
  EXPECT_EQ(*robot_side.shield(7, pas::Vec2(std::nan(""), 0.0)),
            *robot_side.shield(7, pas::Vec2(0.0, 0.0)));
  // with nobody around: the preference, then the acceleration limit from 0.4 m/s
  const pas::Vec2 v = *robot_side.shield(7, pas::Vec2(3.0, 0.0));
  EXPECT_NEAR(v.x(), 0.4 + q.robot_max_accel * q.body.time_step, 1e-12);
  EXPECT_EQ(v.y(), 0.0);
}
