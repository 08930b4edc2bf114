// The paper's circle-crossing scenario (SPEC section 2): one robot among ORCA humans who do not
// see it (unless scenario.robot_visible), with the laser, both occupancy grids and their frame stacks.
// Optionally with static obstacles (docs/walls.md): the corridor and corner layouts, or polygons
// of the user's; without them every episode is the one of before, bit for bit.
//
// Units: metres, seconds, radians; world frame with the robot's goal at the origin.
// Step order: robot action is limited and applied -> humans take one ORCA step -> the robot
// moves -> reward and episode end are judged on the state after the move -> humans at their goal
// get a new one -> laser, grids and stacks are built for the new state.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "pas/common.h"
#include "pas/detector.h"
#include "pas/tracker.h"
#include "pas/geometry.h"
#include "pas/grid.h"
#include "pas/laser.h"
#include "pas/layout.h"
#include "pas/rng.h"
#include "pas/walls.h"

namespace pas {

struct OrcaPerson;  // robot_orca.h

namespace orca {
template <typename Real>
class Simulator;
}

enum class Kinematics : int { kHolonomic = 0, kUnicycle = 1 };
inline constexpr const char* kKinematicsNames[] = {"holonomic", "unicycle"};

// How O_t is computed: ray casting the simulated laser (default), or exact analytic shadows.
enum class GridSource : int { kScan = 0, kAnalytic = 1 };
inline constexpr const char* kGridSourceNames[] = {"scan", "analytic"};

// Per-step outcome codes; discomfort is reported when no episode end happened.
enum InfoCode : std::int32_t {
  kInfoNothing = 0,
  kInfoSuccess = 1,
  kInfoCollision = 2,
  kInfoTimeout = 3,
  kInfoDiscomfort = 4,
};

struct ScenarioParams {
  double time_step = 0.25;        // [s], > 0
  int max_steps = 200;            // episode length limit (50 s); reaching it truncates
  // Humans.
  int num_humans = 6;             // in [0, 1000]
  // Per-episode crowd size: -1 keeps num_humans; a value >= num_humans makes every episode draw
  // its crowd size uniformly from num_humans..num_humans_max (buffers take the largest).
  int num_humans_max = -1;
  // Probability per episode that the humans see the robot: it is then an agent in their ORCA
  // (CrowdNav's robot.visible), at its position with its velocity of the step before; 0: never.
  double robot_visible = 0.0;
  double human_radius_min = 0.3;  // radius ~ U[min, max) [m]
  double human_radius_max = 0.4;
  double human_speed_min = 0.5;   // preferred speed ~ U[min, max) [m/s]
  double human_speed_max = 1.5;
  double circle_radius = 4.0;     // start / goal circle [m]
  double spawn_noise = 1.0;       // start and goal noise ~ U[-n, n)^2 [m]
  double spawn_gap = 0.25;        // extra clearance between spawns and goals [m]
  // Human ORCA (RVO2 semantics).
  double orca_neighbor_dist = 10.0;
  double orca_time_horizon = 5.0;
  double orca_time_horizon_obst = 5.0;
  double orca_radius_pad = 0.01;   // ORCA radius = radius + pad + safety_space
  double orca_safety_space = 0.15;
  // Robot.
  Kinematics kinematics = Kinematics::kHolonomic;
  double robot_radius = 0.3;       // [m]
  double robot_max_speed = 2.0;    // [m/s]
  double robot_max_accel = 1.0;    // holonomic: |dv| <= max_accel * time_step per step [m/s^2]
  double unicycle_max_dv = 0.1;    // unicycle: |dv| per step [m/s]
  double unicycle_max_dtheta = 0.25;  // unicycle: |dtheta| per step [rad]
  double start_half_width = 5.0;   // robot start ~ U[-w, w)^2 [m]
  double min_start_goal_dist = 6.0;  // [m]
  // Reward.
  double success_reward = 10.0;
  double collision_penalty = -5.0;
  double discomfort_dist = 0.25;       // [m] surface gap
  double discomfort_penalty_factor = 10.0;  // reward += factor * dt * (d_min - dist)
  double progress_factor = 2.0;        // reward = factor * (d_goal(t-1) - d_goal(t))
  double spin_penalty = 0.0;           // unicycle: reward -= spin_penalty * dtheta^2
  double back_penalty = 0.0;           // unicycle: reward -= back_penalty * |v| when v < 0
  // Static obstacles (docs/walls.md). Each X with an X_max takes a per-episode range [X, X_max]
  // (-1: X is fixed), drawn from a stream of its own (CrowdEnv::reset).
  Layout layout = Layout::kOpen;   // open: the circle crossing, walls only from `obstacles`
  // Probability per episode that the episode is of the other wall layout (corridor <-> corner,
  // other_wall_layout), so that one policy trains on both; 0: every episode is of `layout`.
  // Drawn from the layout's stream after its six uniforms. Needs a wall layout.
  double layout_mix = 0.0;
  double corridor_width = 3.0;     // corridor: free width between the walls [m]
  double corridor_width_max = -1.0;
  double corridor_length = 12.0;   // corridor: length [m], >= 6
  double corridor_length_max = -1.0;
  double corner_arm_width = 2.5;   // corner: free width of both arms [m]
  double corner_arm_width_max = -1.0;
  double corner_arm_length = 6.0;  // corner: length of each arm beyond the junction [m], >= 3
  double corner_arm_length_max = -1.0;
  double wall_thickness = 0.2;     // the layouts' walls [m]
  double layout_angle = 0.0;       // the scene's rotation about the robot's goal [rad], [0, 2pi]
  double layout_angle_max = -1.0;
  double layout_mirror = 0.0;      // probability per episode that the scene is mirrored
  // Polygons of the user's, counter-clockwise, in the layout's frame (the world frame for
  // `open`); added to the layout's walls. Not in the parameter table: read apart.
  std::vector<Polygon> obstacles;

  void validate() const;  // throws std::invalid_argument naming the parameter
  // The checks of the walls (crowd_walls.cc): ranges, widths that leave room, every obstacle a
  // simple counter-clockwise polygon, and with obstacles of the user's a robot goal and start
  // clear of them and connected at the robot's radius (at both ends of the dimension ranges).
  void validate_walls() const;
  int max_humans() const { return num_humans_max > num_humans ? num_humans_max : num_humans; }
  // Whether episodes differ in crowd size or in the robot's visibility.
  bool randomized() const { return num_humans_max >= 0 || robot_visible > 0.0; }
  // Whether the scene has static obstacles.
  bool has_walls() const { return layout != Layout::kOpen || !obstacles.empty(); }
  // The layouts an episode can be drawn from: `layout`, the other wall layout too with a mix
  // (only that one when layout_mix is 1). What is sized or checked per layout covers them all.
  std::vector<Layout> drawn_layouts() const;
  // The layout of the episode whose layout-stream uniform is u in [0, 1).
  Layout episode_layout(double u) const {
    return layout_mix > 0.0 && u < layout_mix ? other_wall_layout(layout) : layout;
  }

  // The parameter table: f(key, field, rule) for every field, in the order of the dict keys.
  // validate(), the Python dict readers and pas._core.env_param_spec() all read it; the
  // cross-field rules (max >= min, a reachable start) stay in validate().
  template <typename Self, typename F>
  static void for_each_field(Self& self, F&& f) {
    using R = ParamRule;
    f("time_step", self.time_step, R::above(0.0));
    f("max_steps", self.max_steps, R::in(1, 1000000));
    f("num_humans", self.num_humans, R::in(0, 1000));
    f("num_humans_max", self.num_humans_max, R::in(-1, 1000));  // -1 or >= num_humans
    f("robot_visible", self.robot_visible, R::in(0.0, 1.0));
    f("human_radius_min", self.human_radius_min, R::above(0.0));
    f("human_radius_max", self.human_radius_max, R::above(0.0));  // and >= min
    f("human_speed_min", self.human_speed_min, R::at_least(0.0));
    f("human_speed_max", self.human_speed_max, R::at_least(0.0));  // and >= min
    f("circle_radius", self.circle_radius, R::above(0.0));
    f("spawn_noise", self.spawn_noise, R::at_least(0.0));
    f("spawn_gap", self.spawn_gap, R::at_least(0.0));
    f("orca_neighbor_dist", self.orca_neighbor_dist, R::at_least(0.0));
    f("orca_time_horizon", self.orca_time_horizon, R::above(0.0));
    f("orca_time_horizon_obst", self.orca_time_horizon_obst, R::above(0.0));
    f("orca_radius_pad", self.orca_radius_pad, R::at_least(0.0));
    f("orca_safety_space", self.orca_safety_space, R::at_least(0.0));
    f("kinematics", self.kinematics, R::one_of(kKinematicsNames));
    f("robot_radius", self.robot_radius, R::above(0.0));
    f("robot_max_speed", self.robot_max_speed, R::above(0.0));
    f("robot_max_accel", self.robot_max_accel, R::above(0.0));
    f("unicycle_max_dv", self.unicycle_max_dv, R::above(0.0));
    f("unicycle_max_dtheta", self.unicycle_max_dtheta, R::above(0.0));
    f("start_half_width", self.start_half_width, R::above(0.0));
    f("min_start_goal_dist", self.min_start_goal_dist, R::at_least(0.0));  // < w * sqrt(2)
    f("success_reward", self.success_reward, R::any());
    f("collision_penalty", self.collision_penalty, R::any());
    f("discomfort_dist", self.discomfort_dist, R::at_least(0.0));
    f("discomfort_penalty_factor", self.discomfort_penalty_factor, R::any());
    f("progress_factor", self.progress_factor, R::any());
    // Subtracted from the reward: a negative weight would pay the robot for spinning or
    // reversing.
    f("spin_penalty", self.spin_penalty, R::at_least(0.0));
    f("back_penalty", self.back_penalty, R::at_least(0.0));
    f("layout", self.layout, R::one_of(kLayoutNames));
    f("layout_mix", self.layout_mix, R::in(0.0, 1.0));  // 0 with layout open
    f("corridor_width", self.corridor_width, R::above(0.0));  // > 2 (radius + spawn_gap)
    f("corridor_width_max", self.corridor_width_max, R::at_least(-1.0));  // -1 or >= X
    f("corridor_length", self.corridor_length, R::at_least(6.0));
    f("corridor_length_max", self.corridor_length_max, R::at_least(-1.0));
    f("corner_arm_width", self.corner_arm_width, R::above(0.0));  // > 2 (radius + spawn_gap)
    f("corner_arm_width_max", self.corner_arm_width_max, R::at_least(-1.0));
    f("corner_arm_length", self.corner_arm_length, R::at_least(3.0));
    f("corner_arm_length_max", self.corner_arm_length_max, R::at_least(-1.0));
    f("wall_thickness", self.wall_thickness, R::above(0.0));
    f("layout_angle", self.layout_angle, R::in(0.0, kTwoPi));
    f("layout_angle_max", self.layout_angle_max, R::in(-1.0, kTwoPi));
    f("layout_mirror", self.layout_mirror, R::in(0.0, 1.0));
  }
};

// ORCA parameters of the model-based robot (gt-orca / obs-orca baselines and data collection).
struct RobotOrcaParams {
  double neighbor_dist = 10.0;
  int max_neighbors = 10;
  double time_horizon = 5.0;
  double time_horizon_obst = 5.0;
  double safety_space = 0.15;  // added to every radius, robot and human
  double pref_speed = 2.0;     // preferred speed towards the goal [m/s]
  // The robot's share of the avoidance of each person (orca::AgentParams::responsibility): 0.5
  // as RVO2 (the people avoid it too), 1 where they do not see the robot.
  double responsibility = 0.5;
  void validate() const;

  // The parameter table (see ScenarioParams::for_each_field).
  template <typename Self, typename F>
  static void for_each_field(Self& self, F&& f) {
    using R = ParamRule;
    f("neighbor_dist", self.neighbor_dist, R::at_least(0.0));
    f("max_neighbors", self.max_neighbors, R::at_least(0));
    f("time_horizon", self.time_horizon, R::above(0.0));
    f("time_horizon_obst", self.time_horizon_obst, R::above(0.0));
    f("safety_space", self.safety_space, R::at_least(0.0));
    f("pref_speed", self.pref_speed, R::at_least(0.0));
    f("responsibility", self.responsibility, R::in(0.0, 1.0));
  }
};

struct EnvParams {
  ScenarioParams scenario;
  LaserParams laser;
  GridParams grid;
  DetectorParams detector;  // faults of the person detector; all zero: a perfect detector
  TrackerParams tracker;    // the model-based robot's person tracker (tracker.h)
  GridSource grid_source = GridSource::kScan;
  int obs_frames = 4;  // T_O: stacked observation grids, oldest first
  int gt_frames = 1;   // stacked ground-truth grids (4 for the Seq-GT methods)
  void validate() const;
  int state_dim() const { return scenario.kinematics == Kinematics::kUnicycle ? 7 : 4; }

  // The parameter table of the top-level fields; the sections have their own.
  template <typename Self, typename F>
  static void for_each_field(Self& self, F&& f) {
    f("grid_source", self.grid_source, ParamRule::one_of(kGridSourceNames));
    f("obs_frames", self.obs_frames, ParamRule::in(1, 64));
    f("gt_frames", self.gt_frames, ParamRule::in(1, 64));
  }
};

struct StepResult {
  float reward = 0.0f;
  bool terminated = false;
  bool truncated = false;
  std::int32_t code = kInfoNothing;
  float min_dist = 0.0f;       // smallest surface gap robot-human after the move [m]
  bool swept_collision = false;  // the bodies overlapped at some time during the step
  bool wall_collision = false;   // the collision (code kInfoCollision) was with a wall
};

// Running totals of the current episode.
struct EpisodeStats {
  std::uint64_t seed = 0;
  int steps = 0;
  double ret = 0.0;            // undiscounted return
  double path_length = 0.0;    // [m]
  int discomfort_steps = 0;
  bool swept_collision = false;
};

// A constructed scene (CrowdEnv::set_scene): exact positions for tests of the reward and the
// episode end. World frame, goal at the origin.
struct Scene {
  Vec2 robot_position{0, 0};  // [m]
  Vec2 robot_velocity{0, 0};  // holonomic [m/s]; ignored by the unicycle (see speed)
  double robot_heading = 0.0;  // unicycle [rad]
  double robot_speed = 0.0;    // unicycle v [m/s]
  std::vector<Circle> humans;  // centre [m] and radius [m]; humans start at rest
  std::vector<Vec2> human_goals;  // [m]; a human at its goal stands still
  // Static obstacles (counter-clockwise polygons) and the route's waypoints; they replace the
  // episode's (none when empty).
  std::vector<Polygon> walls;
  std::vector<Vec2> waypoints;
};

class CrowdEnv {
 public:
  explicit CrowdEnv(const EnvParams& params);
  ~CrowdEnv();
  CrowdEnv(CrowdEnv&&) noexcept;
  CrowdEnv& operator=(CrowdEnv&&) noexcept;

  const EnvParams& params() const { return params_; }

  // Starts the episode of `seed`: the same seed gives the same episode on every build. With
  // per-episode ranges (scenario.num_humans_max, scenario.robot_visible, detector.*_max) the
  // episode's crowd size, visibility and fault levels come first, from a stream of their own
  // (two jumps of the seed's generator): without ranges no draw is taken from it and the
  // episodes are those of before.
  void reset(std::uint64_t seed);

  // Holonomic: action = desired world-frame velocity (vx, vy) [m/s]; the step keeps |dv| within
  // max_accel * dt and |v| within max_speed. Unicycle: action = (dv [m/s], dtheta [rad]),
  // clipped to their per-step limits, |v| <= max_speed. Non-finite actions count as zero.
  StepResult step(double a0, double a1);

  // Replaces the current state by `scene` (sizes: num_humans()) without the spawn rules; the
  // episode's counters restart at 0 and the observation is rebuilt. For tests.
  void set_scene(const Scene& scene);

  // The action the ORCA robot would take now: against every human (ground_truth) or only the
  // detections of the current observation (detections()): humans at their detected positions
  // with the tracker's velocities, phantoms standing still. With walls it also avoids every
  // wall (ground_truth) or the walls its laser hits this step (walls_seen()), and heads for the
  // route's next point (the goal once the straight way there is clear).
  Vec2 orca_action(bool ground_truth, const RobotOrcaParams& orca) const;

  // The obs-orca shield (model.shield): the velocity obs-orca's ORCA step chooses now (the same
  // detections and seen walls as orca_action(false)) when its preferred velocity is `pref`, a
  // holonomic robot's action [m/s] (a non-finite one counts as zero). Throws
  // std::invalid_argument for a unicycle.
  Vec2 orca_shield(const Vec2& pref, const RobotOrcaParams& orca) const;

  // Observation and ground-truth stacks, oldest frame first (codes of grid.h).
  void copy_obs_stack(std::uint8_t* out) const;
  void copy_gt_stack(std::uint8_t* out) const;
  void robot_state(float* out) const;  // state_dim() values, see EnvParams::state_dim

  // State, for evaluation, pictures and tests.
  const Vec2& robot_position() const { return robot_pos_; }
  const Vec2& robot_velocity() const { return robot_vel_; }
  double robot_heading() const { return robot_theta_; }
  double robot_speed_command() const { return unicycle_v_; }  // unicycle v
  const Vec2& goal() const { return goal_; }
  int num_humans() const { return static_cast<int>(humans_.size()); }  // of this episode
  bool robot_visible() const { return robot_seen_; }  // the humans see the robot this episode
  const DetectorParams& detector_levels() const { return detector_.params(); }  // this episode
  // This episode's layout (one of scenario.drawn_layouts()).
  Layout layout() const { return dims_.layout; }
  const std::vector<Circle>& humans() const { return humans_; }
  const std::vector<Vec2>& human_velocities() const { return human_vel_; }
  const std::vector<Vec2>& human_goals() const { return human_goal_; }
  // Humans whose detection is in the current observation (after the detector's faults).
  const std::vector<std::uint8_t>& detected() const { return detected_; }
  // The detections painted into the current O_t (see detector.h), phantoms included.
  const std::vector<Detection>& detections() const { return detector_.current(); }
  const std::vector<int>& last_seen_step() const { return last_seen_; }  // -1: never
  // Per human: the tracker's velocity of its newest detection [m/s] (what obs-orca sees;
  // tracker.h; meaningful where last_seen_step() is this step).
  const std::vector<Vec2>& observed_velocities() const { return observed_vel_; }
  const std::vector<float>& scan() const { return ranges_; }
  // Static obstacles of this episode (world frame), the route's waypoints, and per polygon
  // whether a laser beam hit one of its edges this step.
  const Walls& walls() const { return walls_; }
  const std::vector<Vec2>& waypoints() const { return waypoints_; }
  std::vector<std::uint8_t> walls_seen() const;  // computed from the current scan
  int step_count() const { return stats_.steps; }
  const EpisodeStats& stats() const { return stats_; }

 private:
  // The people and walls the robot's ORCA avoids: every human and wall (ground_truth) or the
  // current detections and the walls seen this step.
  void orca_scene(bool ground_truth, std::vector<OrcaPerson>& people,
                  std::vector<const Polygon*>& obstacles) const;
  void resize_crowd(int n);  // the per-human vectors
  void draw_episode_settings(std::uint64_t seed);  // crowd size, visibility, fault levels
  // Scenes with walls (crowd_walls.cc): the episode's layout dimensions and frame from their
  // own stream, then walls, robot start and goal, and humans from the scenario's.
  void draw_layout(std::uint64_t seed);
  void place_scene();
  void place_open_robot(ReachMap* reach);
  void place_layout_robot(ReachMap* reach);
  void place_layout_humans();
  // A goal in the zone clear of the walls, and if the trials find one, of the robot, its goal
  // and humans 0..others-1 but h (the layout's frame, or the world's when `world`); false when
  // no trial was clear of the walls.
  bool layout_goal(int h, int zone, int others, bool world, Vec2& goal);
  void use_walls(const std::vector<Polygon>& world_walls);  // walls_, the crowd's obstacles
  bool clear_of_walls(const Vec2& p, double r) const;
  // The route's next point from p, towards `goal` through `via` (the waypoint or a human's own
  // point near it), for someone who must keep `clearance` from the walls; `passed` tells
  // whether the waypoint is behind (updated here: the waypoint is passed within
  // waypoint_reach_ of via, or once the straight way to the goal is clear).
  Vec2 route_target(const Vec2& p, const Vec2& goal, const Vec2& via, double clearance,
                    int& passed) const;
  Vec2 human_via_point(int zone);  // a human's own waypoint (world frame) towards the zone
  bool hits_wall(const Vec2& from, const Vec2& to) const;  // the robot's move, disk or path
  void build_crowd();  // the humans' ORCA agents (and the robot's when it is seen)
  void draw_body(int h);  // radius, then preferred speed of human h
  void spawn_humans();
  bool clear_of_others(int self, const Vec2& p, double r) const;
  void renew_goal(int h);
  // One ORCA step of the humans towards their goals (or the route's next point), the robot
  // among them when they see it (at its position with `seen_velocity`); keeps prev_human_.
  void move_humans(const Vec2& seen_velocity);
  void observe();  // laser, detection, grids, stacks
  // Walls in the newest frames: G_t's static occupancy, O_t's seen wall cells.
  void observe_walls(std::uint8_t* obs, std::uint8_t* gt);
  // The wall edges whose outer side faces the robot (every edge of a wall it is inside): a ray
  // from outside a polygon enters it through such an edge, so the laser needs no others.
  void select_front_edges();
  // Fresh episode statistics for `seed`, the progress baseline, no one seen yet; observes.
  void begin_episode(std::uint64_t seed);
  double min_gap() const;

  EnvParams params_;
  Laser laser_;
  GridBuilder grids_;
  Detector detector_;
  std::unique_ptr<orca::Simulator<double>> crowd_;
  Rng rng_;

  Vec2 robot_pos_{0, 0}, robot_vel_{0, 0}, goal_{0, 0};
  double robot_theta_ = 0.0, unicycle_v_ = 0.0, unicycle_omega_ = 0.0;
  bool robot_seen_ = false;
  double prev_goal_dist_ = 0.0;
  std::vector<Circle> humans_;
  std::vector<double> human_pref_speed_;
  std::vector<Vec2> human_vel_, human_goal_;
  std::vector<std::uint8_t> visible_;  // humans the laser sees this step
  std::vector<std::uint8_t> detected_;
  std::vector<int> last_seen_;
  std::vector<PersonTrack> tracks_;  // the robot's tracker, one per human (tracker.h)
  std::vector<Vec2> observed_vel_;
  std::vector<Vec2> prev_human_;  // positions before the step (swept test)
  std::vector<Circle> detection_disks_;
  std::vector<float> ranges_;
  std::vector<std::int16_t> hit_ids_;
  // Static obstacles of the episode (world frame) and what goes with them.
  Walls walls_;
  std::vector<Vec2> waypoints_;
  double waypoint_reach_ = 1.0;  // a waypoint is passed within this of it [m]
  LayoutDims dims_;
  LayoutPlan plan_;     // the layout frame's areas (humans' goal zones)
  SceneFrame frame_;    // layout frame -> world frame
  std::vector<int> human_zone_;    // per human: the goal zone of its current goal
  std::vector<int> human_route_;   // per human: 1 once the waypoint is passed
  std::vector<Vec2> human_via_;    // per human: its own point near the waypoint (world frame)
  int robot_route_ = 0;            // 1 once the robot has passed the waypoint
  std::vector<std::int16_t> segment_ids_;  // per beam: index into front_edges_, -1 none
  std::vector<Segment> front_edges_;
  std::vector<int> front_ids_;  // the index in walls_.edges() of every front edge

  // Ring buffers of frames; head_ is the slot of the newest frame.
  std::vector<std::uint8_t> obs_ring_, gt_ring_;
  int obs_head_ = 0, gt_head_ = 0;
  EpisodeStats stats_;
};

}  // namespace pas
