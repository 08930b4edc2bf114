#include "pas_ros/obs_orca.h"

#include <cmath>
#include <stdexcept>

#include "pas/common.h"

namespace pas_ros {

void ObsOrcaParams::validate() const {
  pas::validate_fields(orca, "robot_orca_");
  body.validate();
  if (!(std::isfinite(person_radius) && person_radius > 0))
    throw std::invalid_argument("parameter person_radius > 0");
  if (!(std::isfinite(robot_max_accel) && robot_max_accel > 0))
    throw std::invalid_argument("robot_max_accel > 0 (the model's limits.robot_max_accel)");
  TrackerParams{tracker_gate, body.time_step, tracker}.validate();
}

ObsOrca::ObsOrca(const ObsOrcaParams& p)
    : p_(p), tracker_(TrackerParams{p.tracker_gate, p.body.time_step, p.tracker}) {
  p_.validate();
}

pas::Vec2 ObsOrca::action(const pas::RobotOrcaState& robot, const pas::Vec2& goal,
                          const std::vector<pas::Vec2>& people, double stamp, std::int64_t seq) {
  const std::vector<pas::Vec2>& vel = tracker_.update(people, stamp);
  people_.clear();
  for (std::size_t k = 0; k < people.size(); ++k)
    people_.push_back({pas::Circle{people[k], p_.person_radius}, vel[k]});
  if (scenes_.size() == kScenesKept) scenes_.pop_front();
  scenes_.push_back({seq, robot, people_});
  return pas::robot_orca_action(p_.orca, p_.body, robot, goal, true, people_);
}

std::optional<pas::Vec2> ObsOrca::shield(std::int64_t seq, const pas::Vec2& pref) const {
  for (auto it = scenes_.rbegin(); it != scenes_.rend(); ++it)
    if (it->seq == seq) {
      pas::RobotOrcaBody body = p_.body;
      body.kinematics = pas::Kinematics::kHolonomic;  // a velocity in, a velocity out
      const bool finite = std::isfinite(pref.x()) && std::isfinite(pref.y());
      const pas::Vec2 v = pas::robot_orca_velocity(p_.orca, body, it->robot,
                                                   finite ? pref : pas::Vec2(0.0, 0.0),
                                                   it->people);
      // CrowdEnv::step's limits, in its order
      pas::Vec2 dv = v - it->robot.velocity;
      const double max_dv = p_.robot_max_accel * p_.body.time_step, n = dv.norm();
      if (n > max_dv) dv *= max_dv / n;
      pas::Vec2 out = it->robot.velocity + dv;
      const double speed = out.norm();
      if (speed > p_.body.max_speed) out *= p_.body.max_speed / speed;
      return out;
    }
  return std::nullopt;
}

}  // namespace pas_ros
