// The model-based robot's planner: one ORCA step of the robot among the people it knows of, and
// the unicycle's (dv, dtheta) towards the velocity ORCA chose.
//
// CrowdEnv::orca_action (gt-orca and obs-orca, the prior of model.prior) and the ROS driver (the
// obs-orca action it sends with every observation, from its own tracked detections) both call
// robot_orca_action, so that the robot computes the simulator's obs-orca action from the same
// inputs bit for bit.
//
// Units: metres, seconds, radians, metres per second; any fixed world frame (the env's world, the
// driver's map). float64 throughout (orca::Simulator<double>).
#pragma once

#include <vector>

#include "pas/crowd.h"
#include "pas/geometry.h"
#include "pas/walls.h"

namespace pas {

// The scenario values the planner reads (ScenarioParams has them all: of()).
struct RobotOrcaBody {
  double time_step = 0.25;   // [s], > 0: ORCA's collision case resolves overlaps within it
  double radius = 0.3;       // robot_radius [m], > 0
  double radius_pad = 0.01;  // orca_radius_pad: added to every ORCA radius [m], >= 0
  double max_speed = 2.0;    // robot_max_speed: the fastest velocity ORCA may choose [m/s], > 0
  Kinematics kinematics = Kinematics::kHolonomic;

  static RobotOrcaBody of(const ScenarioParams& s) {
    return {s.time_step, s.robot_radius, s.orca_radius_pad, s.robot_max_speed, s.kinematics};
  }
  // Throws std::invalid_argument naming the field (prefix + name) when a value is out of range.
  void validate(const char* prefix = "") const;
};

// The robot's state as the planner sees it.
struct RobotOrcaState {
  Vec2 position{0, 0};  // [m]
  Vec2 velocity{0, 0};  // [m/s], world frame (a unicycle's: its speed along its heading)
  double heading = 0;   // unicycle [rad]
  double speed = 0;     // unicycle forward speed v [m/s]
};

// A person as the planner sees it: a disk (centre [m], body radius [m], without pads) and its
// velocity [m/s]. Its preferred velocity and speed limit are not needed: in RVO2's semantics an
// agent's new velocity depends on its neighbours' positions, velocities and radii only (each
// neighbour's ORCA line: Simulator::add_agent_lines), and one do_step() computes every new
// velocity before any agent moves, so the robot's answer is the same whatever they would do.
struct OrcaPerson {
  Circle disk;
  Vec2 velocity{0, 0};
};

// The robot's action after one ORCA step from `robot` towards `target` among `people` (at most
// o.max_neighbors of them within o.neighbor_dist are considered, nearest first) and the
// counter-clockwise `obstacles` (world frame; none: an open scene).
//   radius of the robot = body.radius + body.radius_pad + o.safety_space, of a person its disk's
//   radius + body.radius_pad + o.safety_space; preferred velocity o.pref_speed towards the
//   target, shrinking linearly within 1 m of it when `arrive` (the goal itself; a waypoint on
//   the way keeps full speed).
// Returns the env's action: holonomic, ORCA's velocity (vx, vy) [m/s]; unicycle, (dv [m/s],
// dtheta [rad]): turn towards ORCA's velocity and match its forward component (a standstill
// velocity brakes to v = 0 without turning). Not validated here (callers validate their
// parameters once); the thread's planner is reused from call to call.
Vec2 robot_orca_action(const RobotOrcaParams& o, const RobotOrcaBody& body,
                       const RobotOrcaState& robot, const Vec2& target, bool arrive,
                       const std::vector<OrcaPerson>& people,
                       const std::vector<const Polygon*>& obstacles = {});

// The velocity [m/s] one ORCA step of the robot chooses among `people` and `obstacles` (as in
// robot_orca_action) when its preferred velocity is `pref` [m/s], whatever the kinematics:
// the velocity closest to `pref` that keeps clear of them over ORCA's horizons, within
// body.max_speed. robot_orca_action is this with pref = o.pref_speed towards its target; the
// obs-orca shield (model.shield) is this with pref = the policy's action.
Vec2 robot_orca_velocity(const RobotOrcaParams& o, const RobotOrcaBody& body,
                         const RobotOrcaState& robot, const Vec2& pref,
                         const std::vector<OrcaPerson>& people,
                         const std::vector<const Polygon*>& obstacles = {});

}  // namespace pas
