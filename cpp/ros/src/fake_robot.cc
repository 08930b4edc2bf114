#include "pas_ros/fake_robot.h"

#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/LaserScan.h>

namespace pas_ros {

namespace {

geometry_msgs::Quaternion yaw_quat(double yaw) {
  geometry_msgs::Quaternion q;
  q.z = std::sin(yaw / 2);
  q.w = std::cos(yaw / 2);
  return q;
}

geometry_msgs::TransformStamped transform(const std::string& parent, const std::string& child,
                                          double x, double y, double yaw, const ros::Time& stamp) {
  geometry_msgs::TransformStamped t;
  t.header.stamp = stamp;
  t.header.frame_id = parent;
  t.child_frame_id = child;
  t.transform.translation.x = x;
  t.transform.translation.y = y;
  t.transform.rotation = yaw_quat(yaw);
  return t;
}

bool is_number(const XmlRpc::XmlRpcValue& v) {
  return v.getType() == XmlRpc::XmlRpcValue::TypeDouble ||
         v.getType() == XmlRpc::XmlRpcValue::TypeInt;
}

double number(XmlRpc::XmlRpcValue& v, const std::string& name) {
  if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) return static_cast<double>(v);
  if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) return static_cast<int>(v);
  throw std::invalid_argument(name + " must be a number");
}

// One section of a configuration file (env.scenario, env.laser, env.detector) as rosparam loaded
// it, read through the core's parameter table (for_each_field), so that every key means what it
// means to python -m pas.evaluate: a ranged field X (the table has X and X_max) as a number or a
// range [lo, hi], an enum by its name. Unknown keys (X_max among them: a config file gives the
// range) and wrong types fail, naming the key; `read_apart` are keys the caller reads itself.
template <typename Params>
void read_section(XmlRpc::XmlRpcValue& section, const std::string& prefix, Params& p,
                  const std::set<std::string>& read_apart) {
  if (section.getType() != XmlRpc::XmlRpcValue::TypeStruct)
    throw std::invalid_argument(prefix + " must be a mapping of parameters");
  std::set<std::string> keys, ranged;  // the table's keys; those with an X_max
  Params::for_each_field(p, [&keys](const char* key, auto&, const pas::ParamRule&) {
    keys.insert(key);
  });
  for (const std::string& k : std::set<std::string>(keys))
    if (k.size() > 4 && k.compare(k.size() - 4, 4, "_max") == 0 &&
        keys.count(k.substr(0, k.size() - 4))) {
      keys.erase(k);
      ranged.insert(k.substr(0, k.size() - 4));
    }
  for (auto it = section.begin(); it != section.end(); ++it)
    if (!keys.count(it->first) && !read_apart.count(it->first))
      throw std::invalid_argument("unknown parameter " + prefix + it->first);
  const auto bad = [&prefix](const std::string& key, const char* what) {
    return std::invalid_argument(prefix + key + " must be " + what);
  };
  for (const std::string& k : ranged)
    if (section.hasMember(k) && section[k].getType() == XmlRpc::XmlRpcValue::TypeArray &&
        (section[k].size() != 2 || !is_number(section[k][0]) || !is_number(section[k][1])))
      throw bad(k, "a number or a range [lo, hi]");
  Params::for_each_field(p, [&](const char* key, auto& field, const pas::ParamRule& rule) {
    using T = std::decay_t<decltype(field)>;
    const std::string k(key);
    if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
      // X_max: the upper end of X's range, or -1 when X is one value (the core's convention).
      const std::string base = k.size() > 4 ? k.substr(0, k.size() - 4) : "";
      if (ranged.count(base)) {
        if (section.hasMember(base)) {
          XmlRpc::XmlRpcValue& v = section[base];
          const bool range = v.getType() == XmlRpc::XmlRpcValue::TypeArray;
          if (range && std::is_integral_v<T> && v[1].getType() != XmlRpc::XmlRpcValue::TypeInt)
            throw bad(base, "an integer or a range [lo, hi] of integers");
          field = range ? static_cast<T>(number(v[1], prefix + base)) : static_cast<T>(-1);
        }
        return;
      }
    }
    if (!section.hasMember(k)) return;
    XmlRpc::XmlRpcValue& v = section[k];
    if constexpr (std::is_enum_v<T>) {
      const std::string choices = rule.text();
      if (v.getType() != XmlRpc::XmlRpcValue::TypeString) throw bad(k, choices.c_str());
      const std::string name = v;
      int c = 0;
      while (c < rule.num_choices && name != rule.choices[c]) ++c;
      if (c == rule.num_choices) throw bad(k, choices.c_str());
      field = static_cast<T>(c);
    } else if constexpr (std::is_same_v<T, bool>) {
      if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) throw bad(k, "true or false");
      field = static_cast<bool>(v);
    } else {
      const bool range = ranged.count(k) && v.getType() == XmlRpc::XmlRpcValue::TypeArray;
      XmlRpc::XmlRpcValue& x = range ? v[0] : v;  // a range's lower end is X
      if (std::is_integral_v<T> && x.getType() != XmlRpc::XmlRpcValue::TypeInt)
        throw bad(k, ranged.count(k) ? "an integer or a range [lo, hi] of integers"
                                     : "an integer");
      field = static_cast<T>(number(x, prefix + k));
    }
  });
}

// scenario.obstacles: a list of polygons, each a list of [x, y] vertices (docs/walls.md).
std::vector<pas::Polygon> polygons_of(XmlRpc::XmlRpcValue& v) {
  const std::string name = "env.scenario.obstacles";
  if (v.getType() != XmlRpc::XmlRpcValue::TypeArray)
    throw std::invalid_argument(name + " must be a list of polygons, each a list of [x, y]");
  std::vector<pas::Polygon> out;
  for (int k = 0; k < v.size(); ++k) {
    const std::string at = name + "[" + std::to_string(k) + "]";
    if (v[k].getType() != XmlRpc::XmlRpcValue::TypeArray)
      throw std::invalid_argument(at + " must be a list of [x, y] vertices");
    pas::Polygon poly;
    for (int i = 0; i < v[k].size(); ++i) {
      XmlRpc::XmlRpcValue& xy = v[k][i];
      const std::string where = at + "[" + std::to_string(i) + "]";
      if (xy.getType() != XmlRpc::XmlRpcValue::TypeArray || xy.size() != 2)
        throw std::invalid_argument(where + " must be a pair [x, y]");
      poly.emplace_back(number(xy[0], where), number(xy[1], where));
    }
    out.push_back(std::move(poly));
  }
  return out;
}

// scenario.layout as a mix, {layout: probability per episode} (docs/walls.md), written as the
// core's layout (the first of kLayoutNames' order) and layout_mix (the other one's probability)
// into `sc`, so that the parameter table reads them; the Python loader's rules, named alike.
void layout_mix_of(XmlRpc::XmlRpcValue& sc) {
  const std::string name = "env.scenario.layout";
  XmlRpc::XmlRpcValue& mix = sc["layout"];
  double p[3] = {0.0, 0.0, 0.0}, total = 0.0;
  for (auto it = mix.begin(); it != mix.end(); ++it) {
    int l = 1;
    while (l < 3 && it->first != pas::kLayoutNames[l]) ++l;
    if (l == 3)
      throw std::invalid_argument(name + "." + it->first + ": a mix takes the wall layouts "
                                  "corridor and corner");
    p[l] = number(it->second, name + "." + it->first);
    if (!(p[l] >= 0.0 && p[l] <= 1.0))
      throw std::invalid_argument(name + "." + it->first + " must be a probability in [0, 1]");
    total += p[l];
  }
  if (std::fabs(total - 1.0) > 1e-9)
    throw std::invalid_argument(name + ": the probabilities must sum to 1");
  const int first = p[1] > 0.0 ? 1 : 2;
  sc["layout"] = std::string(pas::kLayoutNames[first]);
  sc["layout_mix"] = first == 1 ? p[2] : 0.0;
}

// The env section of a configuration file (e.g. configs/corridor.yaml, loaded with rosparam into
// ~; launch/sim.launch's config argument): its scenario, laser and detector. The grid side (grid,
// grid_source, obs_frames, ...) and the person tracker (tracker) are the driver's, which takes
// them from the model.
void read_env(XmlRpc::XmlRpcValue& env, const std::string& kinematics, pas::EnvParams& e) {
  if (env.getType() != XmlRpc::XmlRpcValue::TypeStruct)
    throw std::invalid_argument("env must be a mapping (a configuration file's env section)");
  const std::set<std::string> grid_side = {"grid", "grid_source", "obs_frames", "gt_frames",
                                           "grid_dtype", "num_threads", "tracker"};
  for (auto it = env.begin(); it != env.end(); ++it)
    if (it->first != "scenario" && it->first != "laser" && it->first != "detector" &&
        !grid_side.count(it->first))
      throw std::invalid_argument("unknown parameter env." + it->first);
  if (env.hasMember("scenario")) {
    XmlRpc::XmlRpcValue& sc = env["scenario"];
    // The node's kinematics sets the robot's defaults and the launch file's driver: one source.
    if (sc.getType() == XmlRpc::XmlRpcValue::TypeStruct && sc.hasMember("kinematics") &&
        (sc["kinematics"].getType() != XmlRpc::XmlRpcValue::TypeString ||
         static_cast<std::string>(sc["kinematics"]) != kinematics))
      throw std::invalid_argument("env.scenario.kinematics of the configuration is not the "
                                  "node's kinematics (" + kinematics + ")");
    XmlRpc::XmlRpcValue scenario = sc;  // a mix of layouts becomes the table's two keys
    if (scenario.getType() == XmlRpc::XmlRpcValue::TypeStruct && scenario.hasMember("layout") &&
        scenario["layout"].getType() == XmlRpc::XmlRpcValue::TypeStruct)
      layout_mix_of(scenario);
    read_section(scenario, "env.scenario.", e.scenario, {"obstacles"});
    if (scenario.hasMember("obstacles")) e.scenario.obstacles = polygons_of(scenario["obstacles"]);
  }
  if (env.hasMember("laser")) read_section(env["laser"], "env.laser.", e.laser, {});
  if (env.hasMember("detector")) read_section(env["detector"], "env.detector.", e.detector, {});
}

}  // namespace

FakeRobotParams FakeRobotParams::from_ros(const ros::NodeHandle& pnh) {
  FakeRobotParams p;
  pas::ScenarioParams& s = p.env.scenario;
  std::string kinematics = "unicycle";
  pnh.param("kinematics", kinematics, kinematics);
  if (kinematics != "unicycle" && kinematics != "holonomic")
    throw std::invalid_argument("kinematics must be unicycle or holonomic, got " + kinematics);
  s.kinematics = kinematics == "unicycle" ? pas::Kinematics::kUnicycle : pas::Kinematics::kHolonomic;
  const bool uni = s.kinematics == pas::Kinematics::kUnicycle;
  // Defaults: the paper scenario, or the Turtlebot variant for a unicycle (SPEC section 2).
  s.num_humans = uni ? 4 : 6;
  s.human_radius_min = uni ? 0.3 : 0.3;
  s.human_radius_max = uni ? 0.3 : 0.4;
  s.human_speed_min = 0.5;
  s.human_speed_max = uni ? 0.5 : 1.5;
  s.orca_safety_space = uni ? 0.25 : 0.15;
  s.robot_max_speed = uni ? 0.5 : 2.0;
  p.env.laser.range_max = 25.0;  // RPLIDAR A3
  // A configuration file's env section over these defaults (the scenario's layout and walls,
  // its crowd), then the node's own parameters below over both.
  XmlRpc::XmlRpcValue env;
  if (pnh.getParam("env", env)) read_env(env, kinematics, p.env);
  int seed = 1000, num_humans = s.num_humans;
  pnh.param("seed", seed, seed);
  p.seed = static_cast<std::uint64_t>(std::max(0, seed));
  pnh.param("num_humans", num_humans, num_humans);
  s.num_humans = num_humans;
  pnh.param("human_radius_min", s.human_radius_min, s.human_radius_min);
  pnh.param("human_radius_max", s.human_radius_max, s.human_radius_max);
  pnh.param("human_speed_min", s.human_speed_min, s.human_speed_min);
  pnh.param("human_speed_max", s.human_speed_max, s.human_speed_max);
  pnh.param("orca_safety_space", s.orca_safety_space, s.orca_safety_space);
  pnh.param("robot_radius", s.robot_radius, s.robot_radius);
  pnh.param("robot_max_speed", s.robot_max_speed, s.robot_max_speed);
  pnh.param("start_half_width", s.start_half_width, s.start_half_width);
  pnh.param("min_start_goal_dist", s.min_start_goal_dist, s.min_start_goal_dist);
  pnh.param("sim_rate", p.sim_rate, p.sim_rate);
  pnh.param("scan_every", p.scan_every, p.scan_every);
  pnh.param("num_beams", p.env.laser.num_beams, p.env.laser.num_beams);
  pnh.param("range_max", p.env.laser.range_max, p.env.laser.range_max);
  pnh.param("base_max_accel", p.base_max_accel, p.base_max_accel);
  pnh.param("base_max_omega", p.base_max_omega, p.base_max_omega);
  pnh.param("cmd_timeout", p.cmd_timeout, p.cmd_timeout);
  pnh.param("publish_detections", p.publish_detections, p.publish_detections);
  pnh.param("publish_goal", p.publish_goal, p.publish_goal);
  pnh.param("hold_until_command", p.hold_until_command, p.hold_until_command);
  pnh.param("map_frame", p.map_frame, p.map_frame);
  pnh.param("odom_frame", p.odom_frame, p.odom_frame);
  pnh.param("base_frame", p.base_frame, p.base_frame);
  pnh.param("laser_frame", p.laser_frame, p.laser_frame);
  pnh.param("trace_path", p.trace_path, p.trace_path);
  if (!(std::isfinite(p.sim_rate) && p.sim_rate >= 4 && p.sim_rate <= 1000))
    throw std::invalid_argument("sim_rate must be in [4, 1000] Hz");
  if (p.scan_every < 1) throw std::invalid_argument("scan_every must be >= 1");
  const double dt = 1.0 / p.sim_rate;
  s.time_step = dt;
  s.max_steps = 1000000;  // the core's upper bound: 14 h at 20 Hz; the fake robot never resets
  s.robot_max_accel = p.base_max_accel;
  s.unicycle_max_dv = p.base_max_accel * dt;
  s.unicycle_max_dtheta = p.base_max_omega * dt;
  p.env.obs_frames = 1;
  p.env.validate();  // throws, naming the parameter
  return p;
}

FakeRobot::FakeRobot(ros::NodeHandle nh, ros::NodeHandle pnh)
    : p_(FakeRobotParams::from_ros(pnh)), nh_(nh), pnh_(pnh), env_(p_.env) {
  env_.reset(p_.seed);
  scan_pub_ = nh_.advertise<sensor_msgs::LaserScan>("scan", 5);
  det_pub_ = nh_.advertise<geometry_msgs::PoseArray>("detections", 5);
  odom_pub_ = nh_.advertise<nav_msgs::Odometry>("odom", 20);
  goal_pub_ = nh_.advertise<geometry_msgs::PoseStamped>("move_base_simple/goal", 1, true);
  cmd_sub_ = nh_.subscribe("cmd_vel", 10, &FakeRobot::on_cmd, this,
                           ros::TransportHints().tcpNoDelay());
  const ros::Time now = ros::Time::now();
  static_tf_.sendTransform(
      {transform(p_.map_frame, p_.odom_frame, 0, 0, 0, now),
       transform(p_.base_frame, p_.laser_frame, 0, 0, 0, now)});
  if (!p_.trace_path.empty()) {
    trace_.open(p_.trace_path);
    trace_ << "t,x,y,theta,vx,vy,v,goal_dist,min_gap,cmd_age,cmd_vx,cmd_vy,cmd_wz,contacts,"
              "wall_contacts\n";
  }
  start_ = ros::WallTime::now();
  publish_state(now, true);
  if (p_.publish_goal) {
    geometry_msgs::PoseStamped g;
    g.header.stamp = now;
    g.header.frame_id = p_.map_frame;
    g.pose.position.x = env_.goal().x();
    g.pose.position.y = env_.goal().y();
    g.pose.orientation.w = 1.0;
    goal_pub_.publish(g);
  }
  timer_ = nh_.createWallTimer(ros::WallDuration(1.0 / p_.sim_rate), &FakeRobot::on_tick, this);
  ROS_INFO("pas_fake_robot: seed %llu, start (%.2f, %.2f), goal (%.2f, %.2f), %d humans, %s, "
           "layout %s with %zu walls",
           static_cast<unsigned long long>(p_.seed), env_.robot_position().x(),
           env_.robot_position().y(), env_.goal().x(), env_.goal().y(), env_.num_humans(),
           p_.env.scenario.kinematics == pas::Kinematics::kUnicycle ? "unicycle" : "holonomic",
           pas::kLayoutNames[static_cast<int>(env_.layout())],  // the episode's, of a mix too
           env_.walls().polygons().size());
}

void FakeRobot::on_cmd(const geometry_msgs::Twist::ConstPtr& msg) {
  cmd_ = *msg;
  cmd_time_ = ros::WallTime::now();
  have_cmd_ = true;
}

void FakeRobot::on_tick(const ros::WallTimerEvent&) {
  if (p_.hold_until_command && !have_cmd_) {  // the episode's first state, scanned again
    publish_state(ros::Time::now(), true);
    return;
  }
  const double dt = 1.0 / p_.sim_rate;
  const double age = have_cmd_ ? (ros::WallTime::now() - cmd_time_).toSec() : 1e9;
  geometry_msgs::Twist c = age <= p_.cmd_timeout ? cmd_ : geometry_msgs::Twist();
  // Like the Kobuki: whatever arrives is applied (non-finite becomes zero here; the real base
  // would saturate it, which is why the driver is the safety gate).
  auto fin = [](double x) { return std::isfinite(x) ? x : 0.0; };
  const double th = env_.robot_heading();
  pas::StepResult r;
  if (p_.env.scenario.kinematics == pas::Kinematics::kHolonomic) {
    const double vx = fin(c.linear.x), vy = fin(c.linear.y);
    r = env_.step(std::cos(th) * vx - std::sin(th) * vy, std::sin(th) * vx + std::cos(th) * vy);
  } else {
    r = env_.step(fin(c.linear.x) - env_.robot_speed_command(), fin(c.angular.z) * dt);
  }
  ++tick_;
  // The core's wall test (the disk on a wall, or the centre's path through one); a step that
  // also touches a person is that person's contact, as in the core.
  if (r.wall_collision) ++wall_contacts_;
  double gap = 1e9;
  for (const auto& h : env_.humans())
    gap = std::min(gap, (h.center - env_.robot_position()).norm() - h.radius -
                            p_.env.scenario.robot_radius);
  if (gap < 0) ++contacts_;
  publish_state(ros::Time::now(), tick_ % p_.scan_every == 0);
  if (trace_.is_open()) {
    const auto& pos = env_.robot_position();
    const auto& vel = env_.robot_velocity();
    trace_ << (ros::WallTime::now() - start_).toSec() << ',' << pos.x() << ',' << pos.y() << ','
           << env_.robot_heading() << ',' << vel.x() << ',' << vel.y() << ','
           << env_.robot_speed_command() << ',' << (pos - env_.goal()).norm() << ',' << gap << ','
           << std::min(age, 1e3) << ',' << c.linear.x << ',' << c.linear.y << ',' << c.angular.z
           << ',' << contacts_ << ',' << wall_contacts_ << '\n' << std::flush;
  }
}

void FakeRobot::publish_state(const ros::Time& stamp, bool with_scan) {
  const auto& pos = env_.robot_position();
  const auto& vel = env_.robot_velocity();
  const double th = env_.robot_heading();
  tf_.sendTransform(transform(p_.odom_frame, p_.base_frame, pos.x(), pos.y(), th, stamp));
  nav_msgs::Odometry od;
  od.header.stamp = stamp;
  od.header.frame_id = p_.odom_frame;
  od.child_frame_id = p_.base_frame;
  od.pose.pose.position.x = pos.x();
  od.pose.pose.position.y = pos.y();
  od.pose.pose.orientation = yaw_quat(th);
  // Twist in the child frame (REP-105): body-frame velocity.
  od.twist.twist.linear.x = std::cos(th) * vel.x() + std::sin(th) * vel.y();
  od.twist.twist.linear.y = -std::sin(th) * vel.x() + std::cos(th) * vel.y();
  od.twist.twist.angular.z = 0.0;
  if (p_.env.scenario.kinematics == pas::Kinematics::kUnicycle) {
    float st[7];
    env_.robot_state(st);
    od.twist.twist.angular.z = st[6];
  }
  odom_pub_.publish(od);
  if (!with_scan) return;
  const pas::LaserParams& lp = p_.env.laser;
  sensor_msgs::LaserScan sc;
  sc.header.stamp = stamp;
  sc.header.frame_id = p_.laser_frame;
  sc.angle_min = static_cast<float>(lp.angle_min());
  sc.angle_increment = static_cast<float>(lp.angle_increment());
  sc.angle_max = static_cast<float>(lp.angle_min() + lp.angle_increment() * (lp.num_beams - 1));
  sc.scan_time = static_cast<float>(p_.scan_every / p_.sim_rate);
  sc.time_increment = sc.scan_time / lp.num_beams;
  sc.range_min = 0.15f;  // RPLIDAR A3
  sc.range_max = static_cast<float>(lp.range_max);
  sc.ranges = env_.scan();
  for (float& r : sc.ranges)
    if (r < sc.range_min) r = -std::numeric_limits<float>::infinity();  // REP-117: too close
  // The detections carry the scan's stamp, as DR-SPAAM's do (a real detector's come after their
  // scan; the driver waits for them, at most 50 ms).
  if (p_.publish_detections) publish_detections(sc.header);
  scan_pub_.publish(sc);
}

void FakeRobot::publish_detections(const std_msgs::Header& header) {
  const auto& pos = env_.robot_position();
  const double th = env_.robot_heading();
  geometry_msgs::PoseArray pa;
  pa.header = header;
  const double c = std::cos(th), s = std::sin(th);
  // What the simulated detector reports (env.detector; a perfect detector by default).
  for (const pas::Detection& det : env_.detections()) {
    const pas::Vec2 d = det.disk.center - pos;
    geometry_msgs::Pose ps;
    ps.position.x = c * d.x() + s * d.y();
    ps.position.y = -s * d.x() + c * d.y();
    ps.orientation.w = 1.0;
    pa.poses.push_back(ps);
  }
  det_pub_.publish(pa);
}

}  // namespace pas_ros
