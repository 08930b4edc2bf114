#include "pas_ros/driver.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <geometry_msgs/Twist.h>
#include <nav_msgs/OccupancyGrid.h>
#include <sensor_msgs/TimeReference.h>

#include "pas_ros/receipt_log.h"

namespace pas_ros {

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - i;
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

// Host and port of a "tcpq://HOST:PORT" URL, with liblcm's defaults (127.0.0.1, 7700); port 0
// for any other provider.
std::pair<std::string, int> tcpq_endpoint(const std::string& url) {
  const std::string scheme = "tcpq://";
  if (url.compare(0, scheme.size(), scheme) != 0) return {"", 0};
  std::string rest = url.substr(scheme.size());
  rest = rest.substr(0, rest.find('?'));
  const auto colon = rest.find(':');
  const std::string host = colon == 0 || rest.empty() ? "127.0.0.1" : rest.substr(0, colon);
  const int port = colon == std::string::npos ? 7700 : std::atoi(rest.c_str() + colon + 1);
  return {host, port > 0 && port < 65536 ? port : 7700};
}

// Whether something accepts TCP connections on host:port within 200 ms. liblcm's tcpq provider
// prints three lines to stderr at every failed attempt; probing first keeps the driver quiet
// while it waits for the hub.
bool port_accepts(const std::string& host, int port) {
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  if (getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &res) != 0 || !res)
    return false;
  bool ok = false;
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd >= 0) {
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL, 0) | O_NONBLOCK);
    if (connect(fd, res->ai_addr, res->ai_addrlen) == 0) {
      ok = true;
    } else if (errno == EINPROGRESS) {
      pollfd pfd{fd, POLLOUT, 0};
      int err = 0;
      socklen_t len = sizeof err;
      ok = poll(&pfd, 1, 200) == 1 && getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len) == 0 &&
           err == 0;
    }
    close(fd);
  }
  freeaddrinfo(res);
  return ok;
}

}  // namespace

// ---- parameters: the one block -----------------------------------------------------------------

namespace {

// The ROS parameter server under pas_driver's private namespace.
class RosSource : public DriverParams::Source {
 public:
  explicit RosSource(const ros::NodeHandle& pnh) : pnh_(pnh) {}
  bool has(const std::string& key) const override { return pnh_.hasParam(key); }
  void get(const std::string& key, std::string& v) const override { pnh_.param(key, v, v); }
  void get(const std::string& key, double& v) const override { pnh_.param(key, v, v); }
  void get(const std::string& key, int& v) const override { pnh_.param(key, v, v); }
  void get(const std::string& key, bool& v) const override { pnh_.param(key, v, v); }

 private:
  const ros::NodeHandle& pnh_;
};

}  // namespace

DriverParams DriverParams::from_ros(const ros::NodeHandle& pnh) { return read(RosSource(pnh)); }

DriverParams DriverParams::read(const Source& src) {
  DriverParams p;
  src.get("lcm_url", p.lcm_url);
  src.get("observation_channel", p.observation_channel);
  src.get("command_channel", p.command_channel);
  src.get("heartbeat_channel", p.heartbeat_channel);
  src.get("map_frame", p.map_frame);
  src.get("base_frame", p.base_frame);
  std::string kinematics = "unicycle";
  src.get("kinematics", kinematics);
  if (kinematics != "unicycle" && kinematics != "holonomic")
    throw std::invalid_argument("kinematics must be unicycle or holonomic, got " + kinematics);
  p.gate.unicycle = kinematics == "unicycle";
  src.get("time_step", p.time_step);
  src.get("grid_frames", p.grid_frames);
  src.get("grid_size", p.grid.size);
  src.get("grid_resolution", p.grid.resolution);
  src.get("grid_fov_radius", p.grid.fov_radius);
  src.get("grid_heading_aligned", p.grid.heading_aligned);
  src.get("grid_num_beams", p.laser.num_beams);
  src.get("grid_range_max", p.laser.range_max);
  std::vector<std::string> prior_keys = {"robot_radius", "orca_radius_pad", "robot_max_speed",
                                         "tracker_alpha", "tracker_max_gap"};
  pas::RobotOrcaParams::for_each_field(p.obs_orca.orca, [&](const char* key, auto& value,
                                                            const pas::ParamRule&) {
    prior_keys.push_back(std::string("robot_orca_") + key);
    src.get(prior_keys.back(), value);
  });
  src.get("robot_radius", p.obs_orca.body.radius);
  src.get("orca_radius_pad", p.obs_orca.body.radius_pad);
  src.get("robot_max_speed", p.obs_orca.body.max_speed);
  src.get("tracker_alpha", p.obs_orca.tracker.alpha);
  src.get("tracker_max_gap", p.obs_orca.tracker.max_gap);
  src.get("model", p.model);
  if (!p.model.empty()) {
    // The policy input comes from the model; a parameter that is set must agree with it.
    std::vector<std::string> given;
    for (const char* k : {"kinematics", "time_step", "grid_frames", "grid_size", "grid_resolution",
                          "grid_fov_radius", "grid_heading_aligned", "grid_num_beams",
                          "grid_range_max"})
      if (src.has(k)) given.push_back(k);
    for (const std::string& k : prior_keys)
      if (src.has(k)) given.push_back(k);
    p.take_model_geometry(read_model_geometry(p.model), given);
  }
  src.get("person_radius", p.person_radius);
  src.get("tracker_gate", p.obs_orca.tracker_gate);
  src.get("builtin_detector", p.builtin_detector);
  src.get("static_returns", p.static_returns);
  src.get("person_return_margin", p.person_return_margin);
  src.get("detections_timeout", p.detections_timeout);
  src.get("detections_wait", p.detections_wait);
  src.get("detector_max_range", p.detector.max_range);
  src.get("detector_jump_distance", p.detector.jump_distance);
  src.get("detector_min_points", p.detector.min_points);
  src.get("detector_min_width", p.detector.min_width);
  src.get("detector_max_width", p.detector.max_width);
  p.detector.person_radius = p.person_radius;
  src.get("max_linear_speed", p.gate.max_linear_speed);
  src.get("max_angular_speed", p.gate.max_angular_speed);
  src.get("max_linear_accel", p.gate.max_linear_accel);
  src.get("max_angular_accel", p.gate.max_angular_accel);
  src.get("command_timeout", p.gate.command_timeout);
  src.get("zero_hold", p.gate.zero_hold);
  src.get("max_observation_age", p.gate.max_observation_age);
  src.get("publish_rate", p.publish_rate);
  src.get("scan_timeout", p.scan_timeout);
  src.get("odom_timeout", p.odom_timeout);
  src.get("tf_timeout", p.tf_timeout);
  src.get("goal_tolerance", p.goal_tolerance);
  src.get("max_goal_distance", p.max_goal_distance);
  src.get("latency_log", p.latency_log);
  src.get("publish_receipts", p.publish_receipts);
  src.get("lcm_connect_timeout", p.lcm_connect_timeout);
  p.validate();
  return p;
}

ObsOrcaParams DriverParams::obs_orca_params() const {
  ObsOrcaParams o = obs_orca;
  o.person_radius = person_radius;
  o.body.time_step = time_step;
  o.body.kinematics = gate.unicycle ? pas::Kinematics::kUnicycle : pas::Kinematics::kHolonomic;
  return o;
}

void DriverParams::validate() const {
  auto req = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("parameter " + what);
  };
  req(std::isfinite(time_step) && time_step > 0.01 && time_step <= 5, "time_step in (0.01, 5]");
  req(grid_frames >= 1 && grid_frames <= 64, "grid_frames in [1, 64]");
  grid.validate();
  laser.validate();
  detector.validate();
  gate.validate();
  req(std::isfinite(person_radius) && person_radius > 0, "person_radius > 0");
  obs_orca_params().validate();
  req(std::isfinite(person_return_margin) && person_return_margin >= 0 &&
          person_return_margin <= 1.0,
      "person_return_margin in [0, 1] m");
  req(std::isfinite(publish_rate) && publish_rate >= 10 && publish_rate <= 1000,
      "publish_rate in [10, 1000] Hz");
  req(gate.command_timeout + 1.0 / publish_rate <= 0.25 + 1e-9,
      "command_timeout + 1 / publish_rate <= 0.25 s (the 250 ms stop promise)");
  for (double t : {scan_timeout, odom_timeout, tf_timeout, detections_timeout})
    req(std::isfinite(t) && t > 0, "scan/odom/tf/detections timeouts > 0");
  req(std::isfinite(detections_wait) && detections_wait >= 0 && detections_wait < time_step,
      "detections_wait in [0, time_step) s");
  req(std::isfinite(lcm_connect_timeout) && lcm_connect_timeout >= 0,
      "lcm_connect_timeout >= 0");
  req(std::isfinite(goal_tolerance) && goal_tolerance > 0, "goal_tolerance > 0");
  req(std::isfinite(max_goal_distance) && max_goal_distance > 0, "max_goal_distance > 0");
}

namespace {

std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

std::string flag(bool b) { return b ? "true" : "false"; }

// The robot ORCA's values under their driver parameter names (robot_orca_<field>), in the
// table's order.
std::vector<std::pair<std::string, double>> orca_fields(const pas::RobotOrcaParams& o) {
  std::vector<std::pair<std::string, double>> out;
  pas::RobotOrcaParams::for_each_field(o, [&out](const char* key, const auto& v,
                                                 const pas::ParamRule&) {
    out.emplace_back(std::string("robot_orca_") + key, static_cast<double>(v));
  });
  return out;
}

}  // namespace

void DriverParams::take_model_geometry(const ModelGeometry& g,
                                       const std::vector<std::string>& given) {
  if (g.rows != g.cols)
    throw std::invalid_argument("model " + model + " has a " + std::to_string(g.rows) + " x " +
                                std::to_string(g.cols) + " grid; pas_driver builds square grids");
  const std::string kin = gate.unicycle ? "unicycle" : "holonomic";
  // (parameter, the driver's value, the model's value, equal?)
  struct Row {
    std::string key;
    std::string mine, model;
    bool same;
  };
  std::vector<Row> rows = {
      {"kinematics", kin, g.kinematics, kin == g.kinematics},
      {"time_step", num(time_step), num(g.time_step), std::fabs(time_step - g.time_step) < 1e-6},
      {"grid_frames", num(grid_frames), num(g.frames), grid_frames == g.frames},
      {"grid_size", num(grid.size), num(g.rows), grid.size == g.rows},
      {"grid_resolution", num(grid.resolution), num(g.resolution),
       std::fabs(grid.resolution - g.resolution) < 1e-9},
      {"grid_fov_radius", num(grid.fov_radius), num(g.fov_radius),
       std::fabs(grid.fov_radius - g.fov_radius) < 1e-9},
      {"grid_heading_aligned", flag(grid.heading_aligned), flag(g.heading_aligned),
       grid.heading_aligned == g.heading_aligned},
      {"grid_num_beams", num(laser.num_beams), num(g.num_beams), laser.num_beams == g.num_beams},
      {"grid_range_max", num(laser.range_max), num(g.range_max),
       std::fabs(laser.range_max - g.range_max) < 1e-9},
  };
  if (!g.prior.empty() || !g.shield.empty()) {  // the values of the obs-orca it was trained with
    const auto row = [&rows](const std::string& key, double mine, double model) {
      rows.push_back({key, num(mine), num(model), mine == model});
    };
    row("robot_radius", obs_orca.body.radius, g.robot_radius);
    row("orca_radius_pad", obs_orca.body.radius_pad, g.orca_radius_pad);
    row("robot_max_speed", obs_orca.body.max_speed, g.robot_max_speed);
    row("tracker_alpha", obs_orca.tracker.alpha, g.tracker.alpha);
    row("tracker_max_gap", obs_orca.tracker.max_gap, g.tracker.max_gap);
    const auto mine = orca_fields(obs_orca.orca), model_orca = orca_fields(g.robot_orca);
    for (std::size_t k = 0; k < mine.size(); ++k)
      row(mine[k].first, mine[k].second, model_orca[k].second);
  }
  std::string bad;
  for (const Row& r : rows) {
    const bool set = std::find(given.begin(), given.end(), r.key) != given.end();
    if (set && !r.same)
      bad += std::string(bad.empty() ? "" : ", ") + r.key + " " + r.mine + " (driver) vs " +
             r.model + " (model)";
  }
  if (!bad.empty())
    throw std::invalid_argument("model " + model + " (" + g.method + ", " + g.kinematics +
                                ", grid " + num(g.frames) + " x " + num(g.rows) + " x " +
                                num(g.cols) + " at " + num(g.resolution) +
                                " m) does not match the driver's parameters: " + bad +
                                "; unset them to take the model's, or export a policy for them");
  gate.unicycle = g.kinematics == "unicycle";
  time_step = g.time_step;
  grid_frames = g.frames;
  grid.size = g.rows;
  grid.resolution = g.resolution;
  grid.fov_radius = g.fov_radius;
  grid.heading_aligned = g.heading_aligned;
  laser.num_beams = g.num_beams;
  laser.fov = g.laser_fov;
  laser.range_min = g.range_min;
  laser.range_max = g.range_max;
  model_prior = g.prior;
  model_shield = g.shield;
  if (!g.prior.empty() || !g.shield.empty()) {
    obs_orca.orca = g.robot_orca;
    obs_orca.body.radius = g.robot_radius;
    obs_orca.body.radius_pad = g.orca_radius_pad;
    obs_orca.body.max_speed = g.robot_max_speed;
    obs_orca.tracker = g.tracker;
  }
  if (!g.shield.empty()) obs_orca.robot_max_accel = g.robot_max_accel;
}

// ---- set-up --------------------------------------------------------------------------------------

Driver::Driver(ros::NodeHandle nh, ros::NodeHandle pnh)
    : p_(DriverParams::from_ros(pnh)),
      nh_(nh),
      pnh_(pnh),
      t0_(Clock::now()),
      gate_(p_.gate),
      stream_(p_, tf_buffer_,
              {[this](const ObservationStream::Observation& ob, const ObservationStream::Now&) {
                 send_observation_locked(ob);
               },
               [this](double now) { gate_.stop(now); }}) {
  // The LCM link is made (and remade) by the LCM thread: the hub may start after us (roslaunch
  // starts nodes together) or not at all; until it answers, no observation goes out, so no
  // command comes back and the robot stays stopped.
  if (!p_.latency_log.empty()) {
    latency_log_.open(p_.latency_log);
    latency_log_ << "obs_seq,scan_stamp,scan_to_obs_ms,obs_to_cmd_ms,scan_to_cmd_ms,"
                    "scan_receipt_to_cmd_ms,inference_ms\n";
  }
  cmd_pub_ = nh_.advertise<geometry_msgs::Twist>("cmd_vel", 10);
  grid_pub_ = pnh_.advertise<nav_msgs::OccupancyGrid>("grid", 2);
  // Deep enough for a recorder a second behind (about 80 receipts a second in sim.launch).
  if (p_.publish_receipts)
    receipt_pub_ = pnh_.advertise<sensor_msgs::TimeReference>("receipts", 200);
  scan_sub_ = nh_.subscribe("scan", 5, &Driver::on_scan, this, ros::TransportHints().tcpNoDelay());
  det_sub_ = nh_.subscribe("detections", 5, &Driver::on_detections, this,
                           ros::TransportHints().tcpNoDelay());
  odom_sub_ = nh_.subscribe("odom", 20, &Driver::on_odom, this, ros::TransportHints().tcpNoDelay());
  goal_sub_ = nh_.subscribe("move_base_simple/goal", 2, &Driver::on_goal, this);
  // As tf2_ros::TransformListener subscribes, but on this callback queue.
  tf_sub_ = nh_.subscribe("/tf", 100, &Driver::on_tf, this, ros::TransportHints().tcpNoDelay());
  tf_static_sub_ = nh_.subscribe("/tf_static", 100, &Driver::on_tf_static, this,
                                 ros::TransportHints().tcpNoDelay());
  timer_ = nh_.createWallTimer(ros::WallDuration(1.0 / p_.publish_rate), &Driver::on_timer, this);
  lcm_thread_ = std::thread(&Driver::lcm_loop, this);
  ROS_INFO("pas_driver: %s, lcm %s, limits v %.2f m/s w %.2f rad/s, watchdog %.0f ms",
           p_.gate.unicycle ? "unicycle" : "holonomic", p_.lcm_url.c_str(),
           p_.gate.max_linear_speed, p_.gate.max_angular_speed, p_.gate.command_timeout * 1e3);
  const char* axes = p_.grid.heading_aligned ? "the robot's (heading-aligned)" : "the map's";
  if (p_.model.empty())
    ROS_WARN("pas_driver: no model parameter: grid %d x %d x %d at %g m in %s axes from the "
             "parameters, not checked against the policy (pas.infer refuses observations of "
             "another shape, resolution or time step; the axes and field of view it cannot see)",
             p_.grid_frames, p_.grid.size, p_.grid.size, p_.grid.resolution, axes);
  else
    ROS_INFO("pas_driver: grid %d x %d x %d at %g m in %s axes, time step %g s, from %s",
             p_.grid_frames, p_.grid.size, p_.grid.size, p_.grid.resolution, axes, p_.time_step,
             p_.model.c_str());
  const pas::RobotOrcaParams& o = p_.obs_orca.orca;
  ROS_INFO("pas_driver: obs-orca action (pref speed %g m/s, max speed %g m/s, safety space %g m, "
           "horizon %g s, person radius %g m, tracker gate %g m) from %s%s",
           o.pref_speed, p_.obs_orca.body.max_speed, o.safety_space, o.time_horizon,
           p_.person_radius, p_.obs_orca.tracker_gate,
           p_.model_prior.empty() && p_.model_shield.empty() ? "the parameters" : "the model",
           p_.model_prior.empty() ? "" : ", the policy's prior");
  if (!p_.model_shield.empty())
    ROS_INFO("pas_driver: every command goes through the model's %s shield (the velocity "
             "obs-orca's ORCA step chooses with it as its preferred velocity)",
             p_.model_shield.c_str());
}

Driver::~Driver() {
  running_ = false;
  if (lcm_thread_.joinable()) lcm_thread_.join();
  // Leave the base stopped: a last zero on the way out.
  cmd_pub_.publish(geometry_msgs::Twist());
  std::lock_guard<std::mutex> lock(mu_);
  // stderr: rosconsole may already be shut down here.
  if (!chain_ms_.empty())
    std::fprintf(stderr, "pas_driver: scan -> cmd_vel latency p50 %.1f ms p99 %.1f ms over %zu\n",
                 percentile(chain_ms_, 0.5), percentile(chain_ms_, 0.99), chain_ms_.size());
  std::uint64_t refused = 0;
  for (auto n : gate_.refused()) refused += n;
  std::fprintf(stderr,
               "pas_driver: lcm rejected %llu, commands accepted %llu refused %llu, bad scans "
               "%llu, bad goals %llu\n",
               static_cast<unsigned long long>(lcm_rejects_.total()),
               static_cast<unsigned long long>(gate_.accepted()),
               static_cast<unsigned long long>(refused),
               static_cast<unsigned long long>(stream_.bad_scans()),
               static_cast<unsigned long long>(stream_.bad_goals()));
}

double Driver::steady_now() const {
  return std::chrono::duration<double>(Clock::now() - t0_).count();
}

std::string Driver::start_commands() const {
  const int port = tcpq_endpoint(p_.lcm_url).second;
  const std::string infer = "python -m pas.infer --model " +
                            (p_.model.empty() ? std::string("policy.ts") : p_.model) +
                            " --lcm-url " + p_.lcm_url;
  if (port == 0) return infer;
  return "python -m pas.lcm_tools hub --port " + std::to_string(port) + " (or rosrun pas_ros "
         "pas_lcm_hub " + std::to_string(port) + "), then " + infer;
}

bool Driver::connect_lcm() {
  const auto [host, port] = tcpq_endpoint(p_.lcm_url);
  if (port != 0 && !port_accepts(host, port)) return false;
  auto link = std::make_unique<lcm::LCM>(p_.lcm_url);
  if (!link->good()) return false;
  link->subscribe(p_.command_channel, &Driver::on_lcm_command, this);
  link->subscribe(p_.heartbeat_channel, &Driver::on_lcm_heartbeat, this);
  std::lock_guard<std::mutex> lock(mu_);
  lcm_ = std::move(link);
  lcm_up_ = true;
  lcm_up_since_ = steady_now();
  if (warned_no_hub_) ROS_INFO("pas_driver: LCM hub at %s connected", p_.lcm_url.c_str());
  warned_no_hub_ = false;
  return true;
}

void Driver::drop_lcm() {
  std::lock_guard<std::mutex> lock(mu_);
  lcm_up_ = false;
  lcm_.reset();
  lcm_down_since_ = steady_now();
  warned_no_hub_ = true;  // said here, once, until it is back
  ROS_WARN("pas_driver: lost the LCM hub at %s; the robot stops (no commands) until it is back: "
           "%s", p_.lcm_url.c_str(), start_commands().c_str());
}

void Driver::check_inference_locked(double now) {
  // Silent for the grace period since the link came up, or since the last heartbeat.
  const double silent = now - std::max(lcm_up_since_, last_heartbeat_);
  if (!lcm_up_ || warned_no_infer_ || silent <= p_.lcm_connect_timeout) return;
  warned_no_infer_ = true;
  ROS_WARN("pas_driver: no inference process on %s (no heartbeat on %s for %.0f s); the robot "
           "stays stopped. Start it: python -m pas.infer --model %s --lcm-url %s",
           p_.lcm_url.c_str(), p_.heartbeat_channel.c_str(), silent,
           p_.model.empty() ? "policy.ts" : p_.model.c_str(), p_.lcm_url.c_str());
}

void Driver::lcm_loop() {
  const bool tcpq = tcpq_endpoint(p_.lcm_url).second != 0;
  lcm_down_since_ = steady_now();
  while (running_ && ros::ok()) {
    if (!lcm_up_) {  // only this thread sets it
      if (connect_lcm()) continue;
      std::lock_guard<std::mutex> lock(mu_);
      if (!warned_no_hub_ && steady_now() - lcm_down_since_ > p_.lcm_connect_timeout) {
        warned_no_hub_ = true;
        ROS_WARN("pas_driver: %s %s after %.0f s; the robot stays stopped. Start it: %s",
                 tcpq ? "no LCM hub at" : "cannot open LCM", p_.lcm_url.c_str(),
                 p_.lcm_connect_timeout, start_commands().c_str());
      }
      // fall through to the sleep below, with the lock released first
    } else if (lcm_->handleTimeout(50) >= 0) {
      std::lock_guard<std::mutex> lock(mu_);
      check_inference_locked(steady_now());
      continue;
    } else if (tcpq) {  // the hub went away: back to quiet probing
      drop_lcm();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(lcm_up_ ? 50 : 250));
  }
}

// ---- inputs: the stream decides, the driver sends ----------------------------------------------

void Driver::on_odom(const nav_msgs::Odometry::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto at = now();
  stream_.on_odom(msg, at);
  note_receipt_locked(receipt::kOdom, msg->header.stamp, at);
}

void Driver::on_detections(const geometry_msgs::PoseArray::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto at = now();
  stream_.on_detections(msg, at);
  note_receipt_locked(receipt::kDetections, msg->header.stamp, at);
}

void Driver::on_goal(const geometry_msgs::PoseStamped::ConstPtr& msg) {
  const auto base = stream_.lookup(p_.base_frame);
  std::lock_guard<std::mutex> lock(mu_);
  const auto at = now();
  stream_.on_goal(msg, base, at);
  note_receipt_locked(receipt::kGoal, msg->header.stamp, at);
}

namespace {

// What a receipt names a TF message by: its first transform's stamp.
ros::Time tf_stamp(const tf2_msgs::TFMessage& msg) {
  return msg.transforms.empty() ? ros::Time() : msg.transforms.front().header.stamp;
}

}  // namespace

void Driver::on_tf(const ros::MessageEvent<const tf2_msgs::TFMessage>& ev) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto at = now();
  stream_.on_tf(*ev.getConstMessage(), false, ev.getPublisherName(), at);
  note_receipt_locked(receipt::kTf, tf_stamp(*ev.getConstMessage()), at);
}

void Driver::on_tf_static(const ros::MessageEvent<const tf2_msgs::TFMessage>& ev) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto at = now();
  stream_.on_tf(*ev.getConstMessage(), true, ev.getPublisherName(), at);
  note_receipt_locked(receipt::kTfStatic, tf_stamp(*ev.getConstMessage()), at);
}

void Driver::on_scan(const sensor_msgs::LaserScan::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto at = now();
  stream_.on_scan(msg, at);
  note_receipt_locked(receipt::kScan, msg->header.stamp, at);
}

void Driver::note_receipt_locked(const char* input, const ros::Time& stamp,
                                 const ObservationStream::Now& at) {
  if (!p_.publish_receipts) return;
  // Numbered even when nobody listens: a recorder that subscribes late sees how many it missed.
  sensor_msgs::TimeReference r;
  r.header.seq = ++receipt_seq_;
  r.header.stamp = at.ros;
  r.time_ref = stamp;
  r.source = input;
  receipt_pub_.publish(r);
}

void Driver::send_observation_locked(const ObservationStream::Observation& ob) {
  const pas_lcm::observation_t& o = ob.msg;
  timing_[o.seq] = ObsTiming{ob.scan_stamp, ob.scan_receipt, 0.0};
  if (lcm_up_) {
    lcm_->publish(p_.observation_channel, &o);
    gate_.note_observation(o.seq, o.utime, steady_now());
  }
  timing_[o.seq].sent = steady_now();
  while (timing_.size() > 64) timing_.erase(timing_.begin());

  if (grid_pub_.getNumSubscribers() > 0) {
    nav_msgs::OccupancyGrid g;
    g.header.stamp = ob.scan_stamp;
    g.header.frame_id = p_.map_frame;
    g.info.map_load_time = ob.scan_stamp;
    g.info.resolution = static_cast<float>(p_.grid.resolution);
    g.info.width = g.info.height = p_.grid.size;
    // The origin is the outer corner of cell (0, 0); a heading-aligned grid turns with the
    // robot's heading (o.theta, the base_link yaw it was built in) about the robot.
    const double half = 0.5 * p_.grid.size * p_.grid.resolution;
    const double yaw = p_.grid.heading_aligned ? o.theta : 0.0;
    const double c = std::cos(yaw), s = std::sin(yaw);
    g.info.origin.position.x = o.x - half * (c - s);
    g.info.origin.position.y = o.y - half * (s + c);
    g.info.origin.orientation.z = std::sin(yaw / 2);
    g.info.origin.orientation.w = std::cos(yaw / 2);
    g.data.resize(p_.grid.num_cells());
    to_occupancy_values(ob.newest, p_.grid.num_cells(), g.data.data());
    grid_pub_.publish(g);
  }
}

// ---- commands ------------------------------------------------------------------------------------

void Driver::on_lcm_command(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  pas_lcm::velocity_cmd_t m;
  const DecodeError e = decode_velocity_cmd(rbuf->data, rbuf->data_size, &m);
  std::lock_guard<std::mutex> lock(mu_);
  if (e != DecodeError::kOk) {
    lcm_rejects_.add(e);
    ROS_WARN_THROTTLE(5.0, "pas_driver: LCM command rejected (%s), %llu so far",
                      decode_error_name(e), static_cast<unsigned long long>(lcm_rejects_.total()));
    return;
  }
  if (!p_.model_shield.empty() && m.kinematics != 1) {
    // the policy's action is the preferred velocity of obs-orca's ORCA step in the state of the
    // observation it answers (the simulator's CrowdEnv::orca_shield)
    const std::optional<pas::Vec2> v = stream_.shield(m.obs_seq, pas::Vec2(m.vx, m.vy));
    if (!v) {
      ROS_WARN_THROTTLE(5.0, "pas_driver: command refused (it answers observation %lld, which "
                        "the shield does not hold: not among this episode's last %zu)",
                        static_cast<long long>(m.obs_seq), ObsOrca::kScenesKept);
      return;
    }
    m.vx = v->x();
    m.vy = v->y();
  }
  Command c;
  c.seq = m.seq;
  c.obs_seq = m.obs_seq;
  c.obs_utime = m.obs_utime;
  c.unicycle = m.kinematics == 1;
  if (c.unicycle) {
    c.vel = {m.v, 0.0, m.omega};
  } else {  // map frame -> base_link with the newest heading
    const double cy = std::cos(stream_.pose_yaw()), sy = std::sin(stream_.pose_yaw());
    c.vel = {cy * m.vx + sy * m.vy, -sy * m.vx + cy * m.vy, 0.0};
  }
  const double now = steady_now();
  const Verdict v = gate_.offer(c, now);
  if (v != Verdict::kAccepted) {
    ROS_WARN_THROTTLE(5.0, "pas_driver: command refused (%s)", verdict_name(v));
    return;
  }
  warned_watchdog_ = false;
  if (m.obs_seq != last_answered_obs_) {  // a new answer goes out at once
    last_answered_obs_ = m.obs_seq;
    publish_locked(now);
    const auto it = timing_.find(m.obs_seq);
    if (it != timing_.end() && it->second.sent > 0) {
      const double chain = (ros::Time::now() - it->second.scan_stamp).toSec() * 1e3;
      chain_ms_.push_back(chain);
      if (chain_ms_.size() > 100000) chain_ms_.erase(chain_ms_.begin(), chain_ms_.begin() + 50000);
      if (latency_log_.is_open())
        latency_log_ << m.obs_seq << ',' << it->second.scan_stamp.toSec() << ','
                     << (it->second.sent - it->second.scan_receipt) * 1e3 << ','
                     << (now - it->second.sent) * 1e3 << ',' << chain << ','
                     << (steady_now() - it->second.scan_receipt) * 1e3 << ',' << m.inference_ms
                     << '\n' << std::flush;
    }
  }
}

void Driver::on_lcm_heartbeat(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  pas_lcm::heartbeat_t m;
  const DecodeError e = decode_heartbeat(rbuf->data, rbuf->data_size, &m);
  std::lock_guard<std::mutex> lock(mu_);
  if (e != DecodeError::kOk) {
    lcm_rejects_.add(e);
    return;
  }
  last_heartbeat_ = steady_now();
  if (warned_no_infer_) ROS_INFO("pas_driver: inference process on %s is back", p_.lcm_url.c_str());
  warned_no_infer_ = false;
  const bool same_kinematics = (m.kinematics == 1) == p_.gate.unicycle;
  if (!same_kinematics && !warned_kinematics_)
    ROS_ERROR("pas_driver: the inference process runs a %s policy, this driver is %s: its "
              "commands are refused and the robot stays stopped; give pas.infer the driver's "
              "model (%s)", m.kinematics == 1 ? "unicycle" : "holonomic",
              p_.gate.unicycle ? "unicycle" : "holonomic",
              p_.model.empty() ? "no model parameter set" : p_.model.c_str());
  warned_kinematics_ = !same_kinematics;
  if (m.state != infer_state_) {
    static const char* names[] = {"starting", "warming up", "ready", "error"};
    ROS_INFO("pas_driver: inference process %s (answered %lld, rejected %lld, p99 %.1f ms)",
             names[m.state], static_cast<long long>(m.answered), static_cast<long long>(m.rejected),
             m.latency_p99_ms);
    infer_state_ = m.state;
  }
}

void Driver::publish_locked(double now) {
  const bool was_active = gate_.active();
  const ObservationStream::Now at{now, ros::Time::now()};
  const auto out = gate_.output(now, stream_.inputs_ok(at));
  if (was_active && !gate_.active() && !warned_watchdog_) {
    warned_watchdog_ = true;
    ROS_WARN("pas_driver: stopping: %s", !stream_.goal_active() ? "no active goal"
                                         : stream_.inputs_ok(at) ? "no fresh valid command"
                                                                 : "stale scan, odometry or TF");
  }
  if (!out) return;
  geometry_msgs::Twist t;
  t.linear.x = out->vx;
  t.linear.y = out->vy;
  t.angular.z = out->wz;
  cmd_pub_.publish(t);
}

void Driver::on_timer(const ros::WallTimerEvent&) {
  const auto base = stream_.lookup(p_.base_frame);
  std::lock_guard<std::mutex> lock(mu_);
  const auto at = now();
  stream_.on_tick(base, at);
  note_receipt_locked(receipt::kTick, ros::Time(), at);
  publish_locked(at.steady);
}

}  // namespace pas_ros
