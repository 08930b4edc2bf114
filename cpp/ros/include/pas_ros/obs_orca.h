// obs-orca's action on the robot: the simulator's model-based robot (CrowdEnv::orca_action with
// ground_truth false) computed from what the driver has, so that a policy that corrects obs-orca
// (model.prior) gets its prior on the robot as in training. Per observation: the detections'
// velocities from PersonTracker, each detection a disk of person_radius, then
// pas::robot_orca_action towards the goal. No ROS, unit-tested (against the core env's own
// obs-orca on simulated streams).
//
// What differs from the simulator: no walls (the driver knows no polygons; a prior policy
// trained with walls is refused at export), every person has person_radius (the simulator
// knows each one's), and the tracker associates detections where the simulator knows identities.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "pas/crowd.h"
#include "pas/geometry.h"
#include "pas/robot_orca.h"
#include "pas_ros/person_tracker.h"

namespace pas_ros {

struct ObsOrcaParams {
  // The robot's ORCA: config robot_orca.* (driver parameters robot_orca_<name>). The defaults
  // are the Turtlebot's (configs/turtlebot.yaml): the config's, with pref_speed 0.5 m/s.
  pas::RobotOrcaParams orca = turtlebot_orca();
  // time_step and kinematics are the driver's own; robot_radius, orca_radius_pad and
  // robot_max_speed the scenario's (env.scenario.*; the Turtlebot's by default).
  pas::RobotOrcaBody body{0.25, 0.3, 0.01, 0.5, pas::Kinematics::kUnicycle};
  double person_radius = 0.3;  // the body radius of every detection [m] (the driver's)
  // The env's holonomic acceleration limit [m/s^2] (env.scenario.robot_max_accel; a shielded
  // model's metadata limits), applied after the shield as the env applies it.
  double robot_max_accel = 1.0;
  double tracker_gate = 0.75;  // TrackerParams::gate [m]
  // TrackerParams::filter: the model's env.tracker (driver parameters tracker_alpha,
  // tracker_max_gap); the defaults are the paper's finite differences.
  pas::TrackerParams tracker;
  void validate() const;       // throws std::invalid_argument naming the driver parameter

  static pas::RobotOrcaParams turtlebot_orca() {
    pas::RobotOrcaParams o;
    o.pref_speed = 0.5;
    return o;
  }
};

class ObsOrca {
 public:
  explicit ObsOrca(const ObsOrcaParams& p);

  // A new goal: a new episode, nobody tracked, no observation to shield.
  void reset() {
    tracker_.reset();
    scenes_.clear();
  }

  // obs-orca's action (the env's units: holonomic (vx, vy) [m/s], unicycle (dv [m/s], dtheta
  // [rad])) for the robot in `robot` heading for `goal` [m] among the people detected at `stamp`
  // [s] (centres [m]; all in the map frame). Call once per observation, in order; `seq` (the
  // observation's) keeps the robot and the people for shield().
  pas::Vec2 action(const pas::RobotOrcaState& robot, const pas::Vec2& goal,
                   const std::vector<pas::Vec2>& people, double stamp, std::int64_t seq = 0);

  // The obs-orca shield (model.shield) of a holonomic policy's action `pref` (vx, vy) [m/s, map
  // frame] that answers observation `seq`: the velocity pas::robot_orca_velocity chooses with
  // that preferred velocity, the robot and the people as action() had them for that
  // observation, no walls (as the simulator's CrowdEnv::orca_shield in the open), then the
  // env's limits as CrowdEnv::step applies them (the change from that observation's velocity
  // within robot_max_accel * time_step, the speed within body.max_speed). A non-finite `pref`
  // counts as zero. nullopt when `seq` is not among the last kScenesKept observations of this
  // episode.
  std::optional<pas::Vec2> shield(std::int64_t seq, const pas::Vec2& pref) const;

  const PersonTracker& tracker() const { return tracker_; }

  static constexpr std::size_t kScenesKept = 16;

 private:
  struct Scene {
    std::int64_t seq;
    pas::RobotOrcaState robot;
    std::vector<pas::OrcaPerson> people;
  };
  ObsOrcaParams p_;
  PersonTracker tracker_;
  std::vector<pas::OrcaPerson> people_;
  std::deque<Scene> scenes_;  // the newest observations' robot and people, oldest first
};

}  // namespace pas_ros
