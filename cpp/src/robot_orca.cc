#include "pas/robot_orca.h"

#include <cmath>
#include <memory>
#include <string>

#include "pas/common.h"
#include "pas/orca.h"

namespace pas {
namespace {

using OrcaVec = orca::Vector2<double>;
inline OrcaVec to_orca(const Vec2& v) { return {v.x(), v.y()}; }
inline Vec2 from_orca(const OrcaVec& v) { return {v.x, v.y}; }

}  // namespace

void RobotOrcaBody::validate(const char* prefix) const {
  const std::string p(prefix);
  require(std::isfinite(time_step) && time_step > 0, (p + "time_step").c_str(), "> 0", time_step);
  require(std::isfinite(radius) && radius > 0, (p + "robot_radius").c_str(), "> 0", radius);
  require(std::isfinite(radius_pad) && radius_pad >= 0, (p + "orca_radius_pad").c_str(), ">= 0",
          radius_pad);
  require(std::isfinite(max_speed) && max_speed > 0, (p + "robot_max_speed").c_str(), "> 0",
          max_speed);
}

Vec2 robot_orca_velocity(const RobotOrcaParams& o, const RobotOrcaBody& body,
                         const RobotOrcaState& robot, const Vec2& pref,
                         const std::vector<OrcaPerson>& people,
                         const std::vector<const Polygon*>& obstacles) {
  thread_local std::unique_ptr<orca::Simulator<double>> planner;
  orca::AgentParams<double> p;
  p.neighbor_dist = o.neighbor_dist;
  p.max_neighbors = static_cast<std::size_t>(o.max_neighbors);
  p.time_horizon = o.time_horizon;
  p.time_horizon_obst = o.time_horizon_obst;
  p.radius = body.radius + body.radius_pad + o.safety_space;
  p.max_speed = body.max_speed;
  p.responsibility = o.responsibility;
  if (!planner) planner = std::make_unique<orca::Simulator<double>>(body.time_step, p);
  planner->set_time_step(body.time_step);
  planner->clear_agents();
  planner->clear_obstacles();
  if (!obstacles.empty()) {
    std::vector<OrcaVec> vertices;
    for (const Polygon* polygon : obstacles) {
      vertices.clear();
      for (const Vec2& v : *polygon) vertices.push_back(to_orca(v));
      planner->add_obstacle(vertices);
    }
    planner->process_obstacles();
  }
  planner->add_agent(to_orca(robot.position), p, to_orca(robot.velocity));
  planner->set_agent_pref_velocity(0, to_orca(pref));
  for (const OrcaPerson& person : people) {
    // The robot's parameters but the person's radius; the speed limit is the robot's, which
    // changes nothing the robot does (OrcaPerson).
    orca::AgentParams<double> q = p;
    q.radius = person.disk.radius + body.radius_pad + o.safety_space;
    const std::size_t i = planner->add_agent(to_orca(person.disk.center), q,
                                             to_orca(person.velocity));
    planner->set_agent_pref_velocity(i, to_orca(person.velocity));
  }
  planner->do_step();
  return from_orca(planner->agent_velocity(0));
}

Vec2 robot_orca_action(const RobotOrcaParams& o, const RobotOrcaBody& body,
                       const RobotOrcaState& robot, const Vec2& target, bool arrive,
                       const std::vector<OrcaPerson>& people,
                       const std::vector<const Polygon*>& obstacles) {
  Vec2 pref = target - robot.position;
  const double d = pref.norm();
  if (d > 1.0 || (d > 0.0 && !arrive)) pref /= d;
  const Vec2 v = robot_orca_velocity(o, body, robot, pref * o.pref_speed, people, obstacles);
  if (body.kinematics == Kinematics::kHolonomic) return v;
  // Unicycle: turn towards the ORCA velocity and match its forward component.
  const double speed = v.norm();
  if (speed < 1e-9) return Vec2(-robot.speed, 0.0);
  const double dtheta = wrap_angle(std::atan2(v.y(), v.x()) - robot.heading);
  const double forward = speed * std::max(0.0, std::cos(dtheta));
  return Vec2(forward - robot.speed, dtheta);
}

}  // namespace pas
