#include "pas/crowd.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "pas/orca.h"
#include "pas/robot_orca.h"

namespace pas {
namespace {

constexpr int kMaxSpawnTrials = 100;    // per human, as upstream
constexpr int kMaxSpawnRestarts = 1000; // whole-crowd restarts before giving up

using OrcaVec = orca::Vector2<double>;
inline OrcaVec to_orca(const Vec2& v) { return {v.x(), v.y()}; }
inline Vec2 from_orca(const OrcaVec& v) { return {v.x, v.y}; }

// A phantom detection is the size of an average human (0.35 m by default, the driver's
// person_radius).
double phantom_radius(const ScenarioParams& s) {
  return 0.5 * (s.human_radius_min + s.human_radius_max);
}

}  // namespace

void ScenarioParams::validate() const {
  validate_fields(*this, "scenario.");
  require(human_radius_max >= human_radius_min, "scenario.human_radius_max",
          ">= human_radius_min", human_radius_max);
  require(human_speed_max >= human_speed_min, "scenario.human_speed_max", ">= human_speed_min",
          human_speed_max);
  require(min_start_goal_dist < start_half_width * std::sqrt(2.0), "scenario.min_start_goal_dist",
          "in [0, start_half_width * sqrt(2))", min_start_goal_dist);
  require(num_humans_max == -1 || num_humans_max >= num_humans, "scenario.num_humans_max",
          "-1 (fixed) or >= num_humans", num_humans_max);
  validate_walls();
}

void RobotOrcaParams::validate() const { validate_fields(*this, "robot_orca."); }

void EnvParams::validate() const {
  scenario.validate();
  laser.validate();
  grid.validate();
  detector.validate();
  tracker.validate();
  validate_fields(*this, "");
  // The analytic builder paints the humans it finds itself; faults need the detections apart.
  if (grid_source == GridSource::kAnalytic && !detector.faultless())
    throw std::invalid_argument("detector faults need grid_source 'scan', got 'analytic'");
  // The analytic shadows know disks only; walls occlude through the laser.
  if (grid_source == GridSource::kAnalytic && scenario.has_walls())
    throw std::invalid_argument("walls (scenario.layout '" +
                                std::string(kLayoutNames[static_cast<int>(scenario.layout)]) +
                                "' or scenario.obstacles) need grid_source 'scan', got 'analytic'");
}

CrowdEnv::CrowdEnv(const EnvParams& params)
    : params_((params.validate(), params)),
      laser_(params.laser),
      grids_(params.grid, params.laser),
      detector_(params.detector, params.laser, phantom_radius(params.scenario),
                params.scenario.robot_radius + phantom_radius(params.scenario),
                std::min(params.grid.fov_radius, params.laser.range_max)) {
  const ScenarioParams& s = params_.scenario;
  orca::AgentParams<double> defaults;
  defaults.neighbor_dist = s.orca_neighbor_dist;
  defaults.max_neighbors = static_cast<std::size_t>(std::max(0, s.num_humans - 1));
  defaults.time_horizon = s.orca_time_horizon;
  defaults.time_horizon_obst = s.orca_time_horizon_obst;
  crowd_ = std::make_unique<orca::Simulator<double>>(s.time_step, defaults);
  resize_crowd(s.max_humans());  // the largest crowd: no allocation when an episode is smaller
  detection_disks_.reserve(s.max_humans());
  ranges_.resize(params_.laser.num_beams);
  hit_ids_.resize(params_.laser.num_beams);
  segment_ids_.resize(params_.laser.num_beams);
  obs_ring_.resize(static_cast<std::size_t>(params_.obs_frames) * params_.grid.num_cells());
  gt_ring_.resize(static_cast<std::size_t>(params_.gt_frames) * params_.grid.num_cells());
  reset(0);
}

CrowdEnv::~CrowdEnv() = default;
CrowdEnv::CrowdEnv(CrowdEnv&&) noexcept = default;
CrowdEnv& CrowdEnv::operator=(CrowdEnv&&) noexcept = default;

void CrowdEnv::resize_crowd(int n) {
  humans_.resize(n);
  human_pref_speed_.resize(n);
  human_vel_.resize(n);
  human_goal_.resize(n);
  visible_.resize(n);
  detected_.resize(n);
  last_seen_.resize(n);
  tracks_.resize(n);
  prev_human_.resize(n);
  observed_vel_.resize(n);
  human_zone_.assign(n, -1);
  human_route_.assign(n, 0);
  human_via_.assign(n, Vec2::Zero());
}

void CrowdEnv::draw_episode_settings(std::uint64_t seed) {
  const ScenarioParams& s = params_.scenario;
  int n = s.num_humans;
  robot_seen_ = false;
  if (s.randomized() || params_.detector.ranged()) {
    // Six uniforms in a fixed order, whichever ranges are set: crowd size, visibility, then the
    // four fault levels, so that one seed's draws match across settings.
    Rng stream(seed);
    stream.jump();
    stream.jump();
    double u[6];
    for (double& v : u) v = stream.uniform();
    if (s.num_humans_max >= 0)
      n = s.num_humans + static_cast<int>(u[0] * (s.num_humans_max - s.num_humans + 1));
    robot_seen_ = u[1] < s.robot_visible;
    if (params_.detector.ranged()) detector_.set_levels(params_.detector.drawn(u + 2));
  }
  resize_crowd(n);
}

bool CrowdEnv::clear_of_others(int self, const Vec2& p, double r) const {
  const ScenarioParams& s = params_.scenario;
  const double rr = r + s.robot_radius + s.spawn_gap;
  if ((p - robot_pos_).norm() < rr || (p - goal_).norm() < rr) return false;
  for (int j = 0; j < self; ++j) {
    const double d = r + humans_[j].radius + s.spawn_gap;
    if ((p - humans_[j].center).norm() < d || (p - human_goal_[j]).norm() < d) return false;
  }
  return clear_of_walls(p, r);  // the dearest test last
}

void CrowdEnv::draw_body(int h) {
  const ScenarioParams& s = params_.scenario;
  humans_[h].radius = s.human_radius_max > s.human_radius_min
                          ? rng_.uniform(s.human_radius_min, s.human_radius_max)
                          : s.human_radius_min;
  human_pref_speed_[h] = s.human_speed_max > s.human_speed_min
                             ? rng_.uniform(s.human_speed_min, s.human_speed_max)
                             : s.human_speed_min;
}

void CrowdEnv::spawn_humans() {
  const ScenarioParams& s = params_.scenario;
  const double n = s.spawn_noise;
  for (int restart = 0; restart < kMaxSpawnRestarts; ++restart) {
    bool placed_all = true;
    for (int h = 0; h < num_humans() && placed_all; ++h) {
      draw_body(h);
      bool ok = false;
      for (int trial = 0; trial < kMaxSpawnTrials && !ok; ++trial) {
        const double angle = rng_.uniform(0.0, 2 * kPi);
        const double nx = rng_.uniform(-n, n), ny = rng_.uniform(-n, n);
        const Vec2 p(s.circle_radius * std::cos(angle) + nx, s.circle_radius * std::sin(angle) + ny);
        if (clear_of_others(h, p, humans_[h].radius)) {
          humans_[h].center = p;
          ok = true;
        }
      }
      if (!ok) {
        placed_all = false;
        break;
      }
      const double gx = rng_.uniform(-n, n), gy = rng_.uniform(-n, n);
      human_goal_[h] = Vec2(-humans_[h].center.x() + gx, -humans_[h].center.y() + gy);
      human_vel_[h] = Vec2::Zero();
      // With walls the goal must be clear of them too: new noise, a bounded number of times.
      for (int trial = 0; !clear_of_walls(human_goal_[h], humans_[h].radius); ++trial) {
        if (trial == kMaxSpawnTrials) {
          placed_all = false;
          break;
        }
        const double hx = rng_.uniform(-n, n), hy = rng_.uniform(-n, n);
        human_goal_[h] = Vec2(-humans_[h].center.x() + hx, -humans_[h].center.y() + hy);
      }
    }
    if (placed_all) return;
  }
  throw std::runtime_error("could not place " + std::to_string(num_humans()) +
                           " humans on the circle; lower scenario.num_humans or raise "
                           "scenario.circle_radius");
}

void CrowdEnv::renew_goal(int h) {
  const ScenarioParams& s = params_.scenario;
  human_route_[h] = 0;
  if (human_zone_[h] >= 0) {  // a layout's humans walk to the other goal zone
    const int zone = static_cast<int>(plan_.human_goal.size()) - 1 - human_zone_[h];
    if (layout_goal(h, zone, num_humans(), true, human_goal_[h])) human_zone_[h] = zone;
    if (!waypoints_.empty()) human_via_[h] = human_via_point(human_zone_[h]);
    return;
  }
  const double n = s.spawn_noise, r = humans_[h].radius;
  Vec2 g = human_goal_[h];
  for (int trial = 0; trial < kMaxSpawnTrials; ++trial) {
    const double angle = rng_.uniform(0.0, 2 * kPi);
    const double nx = rng_.uniform(-n, n), ny = rng_.uniform(-n, n);
    g = Vec2(s.circle_radius * std::cos(angle) + nx, s.circle_radius * std::sin(angle) + ny);
    bool ok = (g - robot_pos_).norm() >= r + s.robot_radius + s.spawn_gap &&
              (g - goal_).norm() >= r + s.robot_radius + s.spawn_gap && clear_of_walls(g, r);
    for (int j = 0; j < num_humans() && ok; ++j) {
      if (j == h) continue;
      const double d = r + humans_[j].radius + s.spawn_gap;
      ok = (g - humans_[j].center).norm() >= d && (g - human_goal_[j]).norm() >= d;
    }
    if (ok) break;
  }
  human_goal_[h] = g;
}

void CrowdEnv::reset(std::uint64_t seed) {
  const ScenarioParams& s = params_.scenario;
  draw_episode_settings(seed);
  rng_.reseed(seed);
  goal_ = Vec2::Zero();
  robot_vel_ = Vec2::Zero();
  if (s.has_walls()) {
    draw_layout(seed);
    place_scene();
  } else {
    // Robot start: uniform in the square, at least min_start_goal_dist from the goal. The
    // accepted area is at least ~2% of the square for any valid parameters, so this ends.
    for (int trial = 0;; ++trial) {
      robot_pos_ = Vec2(rng_.uniform(-s.start_half_width, s.start_half_width),
                        rng_.uniform(-s.start_half_width, s.start_half_width));
      if ((robot_pos_ - goal_).norm() >= s.min_start_goal_dist) break;
      if (trial > 1000000) throw std::runtime_error("could not sample a robot start");
    }
    spawn_humans();
    if (!walls_.empty() || !waypoints_.empty()) {  // left by set_scene
      use_walls({});
      waypoints_.clear();
    }
  }
  unicycle_v_ = unicycle_omega_ = 0.0;
  // A holonomic base never needs to turn: its sensor frame stays on the world axes. A unicycle
  // starts facing its goal (with walls: the route's first point).
  Vec2 facing = goal_;
  if (!waypoints_.empty()) facing = waypoints_[0];
  robot_theta_ = s.kinematics == Kinematics::kUnicycle
                     ? std::atan2(facing.y() - robot_pos_.y(), facing.x() - robot_pos_.x())
                     : 0.0;
  build_crowd();
  begin_episode(seed);
  // Pad the stacks with the first frame.
  const std::size_t cells = params_.grid.num_cells();
  for (int k = 0; k < params_.obs_frames; ++k)
    if (k != obs_head_)
      std::memcpy(&obs_ring_[k * cells], &obs_ring_[obs_head_ * cells], cells);
  for (int k = 0; k < params_.gt_frames; ++k)
    if (k != gt_head_) std::memcpy(&gt_ring_[k * cells], &gt_ring_[gt_head_ * cells], cells);
}

void CrowdEnv::build_crowd() {
  const ScenarioParams& s = params_.scenario;
  const int nh = num_humans();
  // Everyone a human may avoid: the other humans, and the robot when it is seen.
  const int others = std::max(0, nh - 1) + (robot_seen_ ? 1 : 0);
  orca::AgentParams<double> p;
  p.neighbor_dist = s.orca_neighbor_dist;
  p.max_neighbors = static_cast<std::size_t>(others);
  p.time_horizon = s.orca_time_horizon;
  p.time_horizon_obst = s.orca_time_horizon_obst;
  crowd_->clear_agents();
  for (int h = 0; h < nh; ++h) {
    p.radius = humans_[h].radius + s.orca_radius_pad + s.orca_safety_space;
    p.max_speed = human_pref_speed_[h];
    crowd_->add_agent(to_orca(humans_[h].center), p, OrcaVec(0.0, 0.0));
  }
  if (robot_seen_) {  // agent nh: placed and given its velocity before every step
    p.radius = s.robot_radius + s.orca_radius_pad + s.orca_safety_space;
    p.max_speed = s.robot_max_speed;
    crowd_->add_agent(to_orca(robot_pos_), p, to_orca(robot_vel_));
  }
}

void CrowdEnv::set_scene(const Scene& scene) {
  const ScenarioParams& s = params_.scenario;
  const std::size_t nh = humans_.size();
  if (scene.humans.size() != nh || scene.human_goals.size() != nh)
    throw std::invalid_argument("set_scene: humans and human_goals must hold num_humans = " +
                                std::to_string(nh) + " entries");
  robot_pos_ = scene.robot_position;
  if (s.kinematics == Kinematics::kUnicycle) {
    robot_theta_ = scene.robot_heading;
    unicycle_v_ = scene.robot_speed;
    unicycle_omega_ = 0.0;
    robot_vel_ = Vec2(std::cos(robot_theta_), std::sin(robot_theta_)) * unicycle_v_;
  } else {
    robot_theta_ = 0.0;
    robot_vel_ = scene.robot_velocity;
  }
  for (const Polygon& poly : scene.walls) check_polygon(poly, "set_scene: walls");
  if (!scene.walls.empty() || s.has_walls()) use_walls(scene.walls);
  if (scene.waypoints.size() > 1)
    throw std::invalid_argument("set_scene: at most one waypoint, got " +
                                std::to_string(scene.waypoints.size()));
  waypoints_ = scene.waypoints;
  robot_route_ = 0;
  for (std::size_t h = 0; h < nh; ++h) {
    humans_[h] = scene.humans[h];
    human_goal_[h] = scene.human_goals[h];
    human_vel_[h] = Vec2::Zero();
    human_zone_[h] = -1;
    human_route_[h] = 0;
    if (!waypoints_.empty()) human_via_[h] = waypoints_[0];
    crowd_->set_agent_position(h, to_orca(humans_[h].center));
    crowd_->set_agent_velocity(h, OrcaVec(0.0, 0.0));
    crowd_->set_agent_radius(h, humans_[h].radius + s.orca_radius_pad + s.orca_safety_space);
  }
  begin_episode(stats_.seed);
}

void CrowdEnv::begin_episode(std::uint64_t seed) {
  stats_ = EpisodeStats{};
  stats_.seed = seed;
  prev_goal_dist_ = (robot_pos_ - goal_).norm();
  std::fill(last_seen_.begin(), last_seen_.end(), -1);
  std::fill(tracks_.begin(), tracks_.end(), PersonTrack{});
  std::fill(observed_vel_.begin(), observed_vel_.end(), Vec2::Zero());
  detector_.reset(seed);
  observe();
}

double CrowdEnv::min_gap() const {
  double best = std::numeric_limits<double>::infinity();
  for (const Circle& h : humans_)
    best = std::min(best, (h.center - robot_pos_).norm() - h.radius - params_.scenario.robot_radius);
  return best;
}

void CrowdEnv::move_humans(const Vec2& seen_velocity) {
  const ScenarioParams& s = params_.scenario;
  const int nh = num_humans();
  for (int h = 0; h < nh; ++h) {
    prev_human_[h] = humans_[h].center;
    Vec2 target = human_goal_[h];
    if (!waypoints_.empty()) {
      const double orca_radius = humans_[h].radius + s.orca_radius_pad + s.orca_safety_space;
      target = route_target(humans_[h].center, human_goal_[h], human_via_[h], orca_radius,
                            human_route_[h]);
    }
    Vec2 pref = target - humans_[h].center;
    const double d = pref.norm();
    // Full speed towards a waypoint; towards the goal the raw vector inside 1 m.
    if (d > 1.0 || (d > 0.0 && target != human_goal_[h])) pref /= d;
    crowd_->set_agent_pref_velocity(h, to_orca(pref));
  }
  // The robot, when seen, is an agent that keeps its velocity (its own ORCA result is
  // discarded: the policy moves it).
  if (robot_seen_) {
    crowd_->set_agent_position(nh, to_orca(robot_pos_));
    crowd_->set_agent_velocity(nh, to_orca(seen_velocity));
    crowd_->set_agent_pref_velocity(nh, to_orca(seen_velocity));
  }
  if (nh > 0) crowd_->do_step();
  for (int h = 0; h < nh; ++h) {
    humans_[h].center = from_orca(crowd_->agent_position(h));
    human_vel_[h] = from_orca(crowd_->agent_velocity(h));
  }
}

StepResult CrowdEnv::step(double a0, double a1) {
  const ScenarioParams& s = params_.scenario;
  const double dt = s.time_step;
  if (!std::isfinite(a0) || !std::isfinite(a1)) a0 = a1 = 0.0;
  const Vec2 seen_velocity = robot_vel_;  // what humans who see the robot go by

  // 1. Limit the robot's command.
  double dtheta = 0.0;
  if (s.kinematics == Kinematics::kHolonomic) {
    Vec2 dv = Vec2(a0, a1) - robot_vel_;
    const double max_dv = s.robot_max_accel * dt;
    const double n = dv.norm();
    if (n > max_dv) dv *= max_dv / n;
    robot_vel_ += dv;
    const double speed = robot_vel_.norm();
    if (speed > s.robot_max_speed) robot_vel_ *= s.robot_max_speed / speed;
  } else {
    const double dv = std::clamp(a0, -s.unicycle_max_dv, s.unicycle_max_dv);
    dtheta = std::clamp(a1, -s.unicycle_max_dtheta, s.unicycle_max_dtheta);
    unicycle_v_ = std::clamp(unicycle_v_ + dv, -s.robot_max_speed, s.robot_max_speed);
    unicycle_omega_ = dtheta / dt;
  }

  // 2. Humans: one ORCA step among themselves (and the robot when they see it).
  const int nh = num_humans();
  const std::vector<Vec2>& prev_human = prev_human_;
  move_humans(seen_velocity);

  // 3. Move the robot.
  const Vec2 prev_robot = robot_pos_;
  if (s.kinematics == Kinematics::kHolonomic) {
    robot_pos_ += robot_vel_ * dt;
  } else {
    const double v = unicycle_v_, th = robot_theta_;
    if (std::abs(dtheta) < 1e-9) {
      robot_pos_ += Vec2(std::cos(th), std::sin(th)) * (v * dt);
    } else {
      const double w = dtheta / dt;
      robot_pos_ += Vec2(std::sin(th + dtheta) - std::sin(th), std::cos(th) - std::cos(th + dtheta)) * (v / w);
    }
    robot_theta_ = wrap_angle(th + dtheta);
    robot_vel_ = Vec2(std::cos(robot_theta_), std::sin(robot_theta_)) * v;
  }
  ++stats_.steps;
  stats_.path_length += (robot_pos_ - prev_robot).norm();

  if (!waypoints_.empty())
    route_target(robot_pos_, goal_, waypoints_[0],
                 s.robot_radius + s.orca_radius_pad + s.orca_safety_space, robot_route_);

  // 4. Judge the new state.
  StepResult r;
  const double gap = min_gap();
  const bool wall_hit = !walls_.empty() && hits_wall(prev_robot, robot_pos_);
  bool swept = false;
  for (int h = 0; h < nh; ++h) {
    const double reach = humans_[h].radius + s.robot_radius;
    if (min_distance_along(prev_robot - prev_human[h], robot_pos_ - humans_[h].center) < reach)
      swept = true;
  }
  const double goal_dist = (robot_pos_ - goal_).norm();
  r.min_dist = static_cast<float>(std::min(gap, 1e3));
  r.swept_collision = swept;
  double reward;
  if (gap < 0.0 || wall_hit) {
    reward = s.collision_penalty;
    r.terminated = true;
    r.code = kInfoCollision;
    r.wall_collision = gap >= 0.0;  // a person's collision counts as one, with a wall or not
  } else if (goal_dist < s.robot_radius) {
    reward = s.success_reward;
    r.terminated = true;
    r.code = kInfoSuccess;
  } else {
    if (gap < s.discomfort_dist) {
      reward = s.discomfort_penalty_factor * dt * (gap - s.discomfort_dist);
      r.code = kInfoDiscomfort;
    } else {
      reward = s.progress_factor * (prev_goal_dist_ - goal_dist);
    }
    if (s.kinematics == Kinematics::kUnicycle) {
      reward -= s.spin_penalty * dtheta * dtheta;
      if (unicycle_v_ < 0) reward -= s.back_penalty * std::abs(unicycle_v_);
    }
    if (stats_.steps >= s.max_steps) {
      r.truncated = true;
      r.code = kInfoTimeout;
    }
  }
  if (gap >= 0.0 && gap < s.discomfort_dist) ++stats_.discomfort_steps;
  stats_.swept_collision = stats_.swept_collision || swept;
  prev_goal_dist_ = goal_dist;
  r.reward = static_cast<float>(reward);
  stats_.ret += r.reward;

  // 5. Humans at their goal walk on to a new one.
  for (int h = 0; h < nh; ++h)
    if ((humans_[h].center - human_goal_[h]).norm() < humans_[h].radius) renew_goal(h);

  // 6. Sense.
  observe();
  return r;
}

void CrowdEnv::observe() {
  const int nh = num_humans();
  const std::size_t cells = params_.grid.num_cells();
  const int t = stats_.steps;
  const bool walls = !walls_.empty();
  if (walls) select_front_edges();
  laser_.scan(robot_pos_, robot_theta_, humans_.data(), nh,
              walls ? front_edges_.data() : nullptr,
              walls ? static_cast<int>(front_edges_.size()) : 0, ranges_.data(),
              hit_ids_.data(), walls ? segment_ids_.data() : nullptr);
  obs_head_ = (obs_head_ + 1) % params_.obs_frames;
  gt_head_ = (gt_head_ + 1) % params_.gt_frames;
  std::uint8_t* obs = &obs_ring_[obs_head_ * cells];
  if (params_.grid_source == GridSource::kScan) {
    std::fill(visible_.begin(), visible_.end(), 0);
    const double reach = std::min(params_.laser.range_max, params_.grid.fov_radius);
    for (std::size_t k = 0; k < ranges_.size(); ++k) {
      const int h = hit_ids_[k];
      if (h >= 0 && ranges_[k] >= params_.laser.range_min && ranges_[k] < reach) visible_[h] = 1;
    }
    detector_.update(t, robot_pos_, robot_theta_, humans_.data(), visible_.data(), nh);
    detection_disks_.clear();
    std::fill(detected_.begin(), detected_.end(), 0);
    for (const Detection& d : detector_.current()) {
      detection_disks_.push_back(d.disk);
      if (d.id >= 0) detected_[d.id] = 1;
    }
    grids_.observation_from_scan(robot_pos_, robot_theta_, ranges_.data(),
                                 detection_disks_.data(),
                                 static_cast<int>(detection_disks_.size()), obs);
  } else {
    // Faultless here (EnvParams::validate): the detections are the humans the builder found.
    grids_.observation_analytic(robot_pos_, robot_theta_, humans_.data(), nh, obs,
                                detected_.data());
    detector_.update(t, robot_pos_, robot_theta_, humans_.data(), detected_.data(), nh);
  }
  grids_.ground_truth(robot_pos_, robot_theta_, humans_.data(), nh, &gt_ring_[gt_head_ * cells]);
  if (walls) observe_walls(obs, &gt_ring_[gt_head_ * cells]);

  // The model-based robot's tracker (tracker.h): one track per human, as identities are known
  // (with the default finite differences and position noise sd, the velocity noise is
  // sd * sqrt(2) / time_step per axis).
  for (const Detection& d : detector_.current()) {
    if (d.id < 0) continue;
    const int h = d.id;
    observed_vel_[h] = track_update(tracks_[h], d.disk.center, t, params_.scenario.time_step,
                                    params_.tracker);
    last_seen_[h] = t;
  }
}

void CrowdEnv::copy_obs_stack(std::uint8_t* out) const {
  const std::size_t cells = params_.grid.num_cells();
  const int T = params_.obs_frames;
  for (int k = 0; k < T; ++k)
    std::memcpy(out + k * cells, &obs_ring_[((obs_head_ + 1 + k) % T) * cells], cells);
}

void CrowdEnv::copy_gt_stack(std::uint8_t* out) const {
  const std::size_t cells = params_.grid.num_cells();
  const int T = params_.gt_frames;
  for (int k = 0; k < T; ++k)
    std::memcpy(out + k * cells, &gt_ring_[((gt_head_ + 1 + k) % T) * cells], cells);
}

void CrowdEnv::robot_state(float* out) const {
  out[0] = static_cast<float>(robot_pos_.x() - goal_.x());
  out[1] = static_cast<float>(robot_pos_.y() - goal_.y());
  out[2] = static_cast<float>(robot_vel_.x());
  out[3] = static_cast<float>(robot_vel_.y());
  if (params_.scenario.kinematics == Kinematics::kUnicycle) {
    out[4] = static_cast<float>(robot_theta_);
    out[5] = static_cast<float>(unicycle_v_);
    out[6] = static_cast<float>(unicycle_omega_);
  }
}

void CrowdEnv::orca_scene(bool ground_truth, std::vector<OrcaPerson>& people,
                          std::vector<const Polygon*>& obstacles) const {
  obstacles.clear();
  if (!walls_.empty()) {
    const auto& polygons = walls_.polygons();
    const std::vector<std::uint8_t> seen = walls_seen();
    for (std::size_t k = 0; k < polygons.size(); ++k)
      if (ground_truth || seen[k]) obstacles.push_back(&polygons[k]);
  }
  people.clear();
  if (ground_truth) {
    for (int h = 0; h < num_humans(); ++h) people.push_back({humans_[h], human_vel_[h]});
  } else {
    for (const Detection& d : detector_.current())  // a phantom: untracked, standing still
      people.push_back({d.disk, d.id >= 0 ? observed_vel_[d.id] : Vec2(Vec2::Zero())});
  }
}

Vec2 CrowdEnv::orca_action(bool ground_truth, const RobotOrcaParams& o) const {
  const RobotOrcaBody body = RobotOrcaBody::of(params_.scenario);
  thread_local std::vector<OrcaPerson> people;
  thread_local std::vector<const Polygon*> obstacles;
  orca_scene(ground_truth, people, obstacles);
  Vec2 target = goal_;
  if (!waypoints_.empty()) {
    int passed = robot_route_;
    target = route_target(robot_pos_, goal_, waypoints_[0],
                          body.radius + body.radius_pad + o.safety_space, passed);
  }
  const RobotOrcaState robot{robot_pos_, robot_vel_, robot_theta_, unicycle_v_};
  return robot_orca_action(o, body, robot, target, target == goal_, people, obstacles);
}

Vec2 CrowdEnv::orca_shield(const Vec2& pref, const RobotOrcaParams& o) const {
  const RobotOrcaBody body = RobotOrcaBody::of(params_.scenario);
  if (body.kinematics != Kinematics::kHolonomic)
    throw std::invalid_argument("the obs-orca shield takes a holonomic robot's action (a "
                                "velocity); this scenario's robot is a unicycle");
  thread_local std::vector<OrcaPerson> people;
  thread_local std::vector<const Polygon*> obstacles;
  orca_scene(false, people, obstacles);
  // a non-finite action counts as zero, as in step()
  const Vec2 p = std::isfinite(pref.x()) && std::isfinite(pref.y()) ? pref : Vec2(Vec2::Zero());
  const RobotOrcaState robot{robot_pos_, robot_vel_, robot_theta_, unicycle_v_};
  return robot_orca_velocity(o, body, robot, p, people, obstacles);
}

}  // namespace pas
