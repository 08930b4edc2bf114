// The ROS 1 driver: sensors and goal in, LCM observation out, LCM command in, safe cmd_vel out.
//
// Subscribes: scan (sensor_msgs/LaserScan), detections (geometry_msgs/PoseArray, e.g.
// DR-SPAAM's /dr_spaam_detections), odom (nav_msgs/Odometry), move_base_simple/goal
// (geometry_msgs/PoseStamped), /tf and /tf_static (for map -> base_link and map -> laser frame;
// on the same callback queue as the rest, not a tf2_ros listener thread).
// Publishes: cmd_vel (geometry_msgs/Twist), ~grid (nav_msgs/OccupancyGrid, the newest O_t),
// ~receipts (sensor_msgs/TimeReference, one per input message and timer tick in the order they
// were handled: the receipt log of receipt_log.h, which pas_replay follows).
// LCM: observation_t out, velocity_cmd_t and heartbeat_t in (guarded decode).
// Parameters: read once in DriverParams::from_ros, documented in launch/driver_params.yaml.
// What the inputs make of the observations is ObservationStream (observation_stream.h), which
// pas_replay runs on a rosbag of the same inputs; this class is the ROS and LCM I/O around it.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <lcm/lcm-cpp.hpp>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2/buffer_core.h>
#include <tf2_msgs/TFMessage.h>

#include "pas_ros/cluster_detector.h"
#include "pas_ros/command_gate.h"
#include "pas_ros/lcm_guard.h"
#include "pas_ros/model_metadata.h"
#include "pas_ros/obs_orca.h"
#include "pas_ros/observation_stream.h"
#include "pas_ros/scan_conversion.h"

namespace pas_ros {

struct DriverParams {
  std::string lcm_url = "tcpq://127.0.0.1:7700";
  // Grace for the LCM hub and the inference process [s]: when the hub cannot be reached, or no
  // heartbeat arrives, for this long, the driver says so once (with the command that starts the
  // missing piece) and keeps trying; the robot stays stopped meanwhile.
  double lcm_connect_timeout = 15.0;
  std::string observation_channel = "PAS_OBSERVATION";
  std::string command_channel = "PAS_VELOCITY_CMD";
  std::string heartbeat_channel = "PAS_HEARTBEAT";
  std::string map_frame = "map";
  std::string base_frame = "base_link";
  double time_step = 0.25;          // observation period [s] (the policy's control period)
  int grid_frames = 4;
  pas::GridParams grid;
  pas::LaserParams laser;           // the grid builder's beam layout
  double person_radius = 0.35;      // disk painted per PoseArray detection [m]
  bool builtin_detector = true;     // cluster detector when no PoseArray is fresh
  // The scan's other returns within the grid's reach painted occupied, as the simulator paints
  // its laser's wall returns (docs/walls.md, "On the robot"): a return is a person's when it
  // lies within person_radius + person_return_margin of a detection, else static.
  bool static_returns = true;
  double person_return_margin = 0.1;  // [m]
  double detections_timeout = 1.0;  // a PoseArray older than this is not used [s]
  // While the detector publishes, a due scan waits this long [s] for the PoseArray of its stamp
  // (DR-SPAAM answers a scan tens of ms after it), then the newest is used; < time_step.
  double detections_wait = 0.15;
  ClusterParams detector;
  // obs-orca's action, sent with every observation (the prior of a policy that corrects
  // obs-orca): robot_orca_<name> (config robot_orca.*), robot_radius, orca_radius_pad,
  // robot_max_speed (config env.scenario.*), tracker_alpha and tracker_max_gap (config
  // env.tracker.*), tracker_gate. A model that corrects obs-orca
  // brings its values. Its time step, kinematics and person radius are the driver's own
  // (obs_orca_params()), whatever these hold.
  ObsOrcaParams obs_orca;
  GateParams gate;
  double publish_rate = 20.0;       // cmd_vel rate while active or zeroing [Hz], >= 10
  double scan_timeout = 0.5;        // [s] since the last valid scan
  double odom_timeout = 0.5;        // [s] since the last odometry message
  double tf_timeout = 0.5;          // [s] age of the newest map -> base_link transform
  double goal_tolerance = 0.3;      // goal reached within this distance [m]
  double max_goal_distance = 30.0;  // farther goals are rejected [m]
  std::string latency_log;          // CSV of per-observation latencies ("" = none)
  bool publish_receipts = true;     // the receipt log on ~receipts (receipt_log.h)
  std::string model;                // the policy file: its metadata sets the policy input
  std::string model_prior;          // the model's prior ("obs-orca": it corrects obs-orca; "")
  // The model's shield ("obs-orca": every holonomic command is replaced by the velocity
  // obs-orca's ORCA step chooses with it as the preferred velocity, ObsOrca::shield; "")
  std::string model_shield;

  // Where read() finds a parameter: the ROS parameter server (from_ros, pas_driver) or
  // rosrun-style name:=value arguments (pas_replay). get() leaves `v` unchanged when the key is
  // absent or has another type, as ros::NodeHandle::param does.
  class Source {
   public:
    virtual ~Source() = default;
    virtual bool has(const std::string& key) const = 0;
    virtual void get(const std::string& key, std::string& v) const = 0;
    virtual void get(const std::string& key, double& v) const = 0;
    virtual void get(const std::string& key, int& v) const = 0;
    virtual void get(const std::string& key, bool& v) const = 0;
  };
  static DriverParams read(const Source& src);                // the one parameter block
  static DriverParams from_ros(const ros::NodeHandle& pnh);  // read() from ~ of pas_driver
  void validate() const;
  // obs_orca with the driver's time_step, kinematics and person_radius.
  ObsOrcaParams obs_orca_params() const;
  // Kinematics, time step, grid and laser layout from the model, and for a policy that corrects
  // obs-orca the values of its obs-orca; each parameter named in `given` must already agree, else
  // std::invalid_argument with one line naming every mismatch.
  void take_model_geometry(const ModelGeometry& g, const std::vector<std::string>& given);
};

class Driver {
 public:
  Driver(ros::NodeHandle nh, ros::NodeHandle pnh);
  ~Driver();

 private:
  using Clock = std::chrono::steady_clock;
  double steady_now() const;
  ObservationStream::Now now() const { return {steady_now(), ros::Time::now()}; }

  void on_scan(const sensor_msgs::LaserScan::ConstPtr& msg);
  void on_detections(const geometry_msgs::PoseArray::ConstPtr& msg);
  void on_odom(const nav_msgs::Odometry::ConstPtr& msg);
  void on_goal(const geometry_msgs::PoseStamped::ConstPtr& msg);
  void on_tf(const ros::MessageEvent<const tf2_msgs::TFMessage>& ev);
  void on_tf_static(const ros::MessageEvent<const tf2_msgs::TFMessage>& ev);
  void on_timer(const ros::WallTimerEvent&);
  void on_lcm_command(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void on_lcm_heartbeat(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void lcm_loop();
  bool connect_lcm();                  // quiet for tcpq: probes the hub's port first
  void drop_lcm();                     // after the tcpq hub went away
  void check_inference_locked(double now);  // the one-time "no inference process" line
  std::string start_commands() const;  // how to start the hub and pas.infer for this driver

  void publish_locked(double now);     // gate output -> cmd_vel
  // One receipt on ~receipts: `input` (a receipt:: name) with its stamp, handled at `at`.
  void note_receipt_locked(const char* input, const ros::Time& stamp,
                           const ObservationStream::Now& at);
  // stream_'s observation: out on LCM (when the link is up) and ~grid, noted by the gate.
  void send_observation_locked(const ObservationStream::Observation& ob);

  DriverParams p_;
  ros::NodeHandle nh_, pnh_;
  ros::Subscriber scan_sub_, det_sub_, odom_sub_, goal_sub_, tf_sub_, tf_static_sub_;
  ros::Publisher cmd_pub_, grid_pub_, receipt_pub_;
  ros::WallTimer timer_;
  tf2::BufferCore tf_buffer_;  // written by stream_.on_tf only, under mu_
  std::unique_ptr<lcm::LCM> lcm_;  // replaced by the LCM thread only, under mu_
  std::thread lcm_thread_;
  std::atomic<bool> running_{true};

  std::mutex mu_;  // guards everything below
  Clock::time_point t0_;
  CommandGate gate_;
  ObservationStream stream_;
  std::int64_t last_answered_obs_ = 0;
  std::uint32_t receipt_seq_ = 0;  // receipts published so far
  struct ObsTiming {
    ros::Time scan_stamp;
    double scan_receipt, sent;
  };
  std::map<std::int64_t, ObsTiming> timing_;
  std::vector<double> chain_ms_;
  std::ofstream latency_log_;
  RejectCounts lcm_rejects_;
  int infer_state_ = -1;
  bool warned_watchdog_ = false;
  // The LCM link: each missing piece is reported once, and again only after it came back.
  bool lcm_up_ = false;             // lcm_ is connected and subscribed: observations go out
  double lcm_down_since_ = 0.0;     // steady time the link went (or started) down
  double lcm_up_since_ = 0.0;
  double last_heartbeat_ = -1e9;    // steady time of the newest valid heartbeat
  bool warned_no_hub_ = false, warned_no_infer_ = false, warned_kinematics_ = false;
};

}  // namespace pas_ros
