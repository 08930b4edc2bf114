// The fake robot: the core's crowd (ORCA humans blind to the robot), laser and base as ROS
// topics, so that the whole chain runs on one machine with a real roscore.
//
// Publishes: scan (sensor_msgs/LaserScan like an RPLIDAR A3: 360 degrees, counter-clockwise,
// +inf for no return), detections (geometry_msgs/PoseArray in the laser frame: the humans the
// laser sees, as DR-SPAAM would report them), odom (nav_msgs/Odometry), TF map -> odom (identity,
// static), odom -> base_link, base_link -> laser (identity, static), and once, latched, the
// episode's goal on move_base_simple/goal. Subscribes: cmd_vel (geometry_msgs/Twist, base_link).
// Like a Kobuki base it stops 0.6 s after the last cmd_vel and applies what it receives within
// its own acceleration limits. The robot does not collide physically; contacts are counted.
//
// The scenario: the paper's (holonomic) or the Turtlebot's (unicycle) by default; a configuration
// file of the project's loaded with rosparam into the node's namespace (~env/scenario, ~env/laser,
// ~env/detector; launch/sim.launch's `config` argument) replaces any of it, read through the
// core's parameter tables as python -m pas.evaluate reads it: e.g. configs/corridor.yaml's walls.
// The node's own parameters (num_humans, robot_max_speed, ...) then win over the file's; the time
// step, episode length and the base's acceleration limits are always the node's (sim_rate,
// base_max_accel, base_max_omega), and the file's kinematics must be the node's. The laser stops
// at the walls; the trace counts wall contacts as the core judges them.
#pragma once

#include <fstream>
#include <memory>
#include <string>

#include <geometry_msgs/Twist.h>
#include <std_msgs/Header.h>
#include <ros/ros.h>
#include <tf2_ros/static_transform_broadcaster.h>
#include <tf2_ros/transform_broadcaster.h>

#include "pas/crowd.h"

namespace pas_ros {

struct FakeRobotParams {
  pas::EnvParams env;                 // scenario, laser; time_step = 1 / sim_rate
  std::uint64_t seed = 1000;          // episode seed (start, humans)
  double sim_rate = 20.0;             // crowd and base update rate [Hz]
  int scan_every = 2;                 // publish a scan every this many updates (10 Hz)
  double base_max_accel = 1.0;        // base acceleration limit [m/s^2]
  double base_max_omega = 1.0;        // unicycle base yaw-rate limit [rad/s]
  double cmd_timeout = 0.6;           // stop without cmd_vel for this long [s] (Kobuki: 0.6)
  bool publish_detections = true;
  bool publish_goal = true;
  // Hold the world (humans too) until the first cmd_vel: with sim_rate 4 (the core's 0.25 s) and
  // scan_every 1, update k then answers observation k-1 as in the core env's episode of `seed`.
  bool hold_until_command = false;
  std::string map_frame = "map", odom_frame = "odom", base_frame = "base_link",
              laser_frame = "laser";
  std::string trace_path;             // CSV of the ground truth per update ("" = none)
  static FakeRobotParams from_ros(const ros::NodeHandle& pnh);  // the one parameter block
};

class FakeRobot {
 public:
  FakeRobot(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void on_cmd(const geometry_msgs::Twist::ConstPtr& msg);
  void on_tick(const ros::WallTimerEvent&);
  void publish_state(const ros::Time& stamp, bool with_scan);
  void publish_detections(const std_msgs::Header& header);

  FakeRobotParams p_;
  ros::NodeHandle nh_, pnh_;
  pas::CrowdEnv env_;
  ros::Publisher scan_pub_, det_pub_, odom_pub_, goal_pub_;
  ros::Subscriber cmd_sub_;
  ros::WallTimer timer_;
  tf2_ros::TransformBroadcaster tf_;
  tf2_ros::StaticTransformBroadcaster static_tf_;
  geometry_msgs::Twist cmd_;
  ros::WallTime cmd_time_;
  bool have_cmd_ = false;
  long tick_ = 0;
  long contacts_ = 0;
  long wall_contacts_ = 0;  // steps whose robot touched or crossed a wall (no person contact)
  std::ofstream trace_;
  ros::WallTime start_;
};

}  // namespace pas_ros
