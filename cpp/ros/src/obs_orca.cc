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
  TrackerParams{tracker_gate, body.time_step, tracker}.validate();
}

ObsOrca::ObsOrca(const ObsOrcaParams& p)
    : p_(p), tracker_(TrackerParams{p.tracker_gate, p.body.time_step, p.tracker}) {
  p_.validate();
}

pas::Vec2 ObsOrca::action(const pas::RobotOrcaState& robot, const pas::Vec2& goal,
                          const std::vector<pas::Vec2>& people, double stamp) {
  const std::vector<pas::Vec2>& vel = tracker_.update(people, stamp);
  people_.clear();
  for (std::size_t k = 0; k < people.size(); ++k)
    people_.push_back({pas::Circle{people[k], p_.person_radius}, vel[k]});
  return pas::robot_orca_action(p_.orca, p_.body, robot, goal, true, people_);
}

}  // namespace pas_ros
