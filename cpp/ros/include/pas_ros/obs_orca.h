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

  void reset() { tracker_.reset(); }  // a new goal: a new episode, nobody tracked

  // obs-orca's action (the env's units: holonomic (vx, vy) [m/s], unicycle (dv [m/s], dtheta
  // [rad])) for the robot in `robot` heading for `goal` [m] among the people detected at `stamp`
  // [s] (centres [m]; all in the map frame). Call once per observation, in order.
  pas::Vec2 action(const pas::RobotOrcaState& robot, const pas::Vec2& goal,
                   const std::vector<pas::Vec2>& people, double stamp);

  const PersonTracker& tracker() const { return tracker_; }

 private:
  ObsOrcaParams p_;
  PersonTracker tracker_;
  std::vector<pas::OrcaPerson> people_;
};

}  // namespace pas_ros
