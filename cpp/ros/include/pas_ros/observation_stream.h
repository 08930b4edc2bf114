// The driver's inputs -> observations, without ROS I/O: what pas_driver does with each scan,
// odometry message, PoseArray of detections and goal it receives, and at each timer tick.
//
// pas_driver (driver.cc) calls it from its subscriptions and timer, under its mutex, with the
// steady clock and ROS time of the moment; pas_replay (tools/replay.cc) calls it from a rosbag,
// message by message and tick by tick in the driver's order, with the driver's receipt times as
// both clocks (its receipt log, receipt_log.h). One code path, so that a recording replayed
// offline gives the observations the driver sent.
//
// TF arrives through on_tf like every other input (pas_driver subscribes to /tf and /tf_static
// itself, on its one callback queue; pas_replay reads them from the bag), so that what a scan
// finds in the buffer depends on the order of the messages, not on a listener thread. Not
// thread-safe: the owner serialises the calls.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/time.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2/buffer_core.h>
#include <tf2_msgs/TFMessage.h>

#include "pas_lcm/observation_t.hpp"
#include "pas_ros/obs_orca.h"
#include "pas_ros/scan_conversion.h"

namespace pas_ros {

struct DriverParams;

class ObservationStream {
 public:
  // When an input is handled: `steady` [s] on the owner's monotonic clock (receipt ages: scan,
  // odometry and detections freshness, the odometry wait), `ros` the ROS time then (TF age).
  struct Now {
    double steady;
    ros::Time ros;
  };
  // Pose of a frame in the map frame: (x, y) [m], yaw [rad], and the stamp of the transform.
  struct Pose2 {
    double x, y, yaw;
    ros::Time stamp;
  };
  // An observation as it leaves the stream.
  struct Observation {
    const pas_lcm::observation_t& msg;  // stack, robot state and goal; seq counts from 1
    const std::uint8_t* newest;         // O_t alone: grid.size^2 codes, row-major, row along +y
    ros::Time scan_stamp;               // the scan it was built from
    double scan_receipt;                // that scan's receipt time [s, steady clock]
  };
  struct Hooks {
    std::function<void(const Observation&, const Now&)> observation;  // each one made
    std::function<void(double steady)> stop;  // goal reached or replaced: old commands are void
  };

  // `p` and `tf` must outlive the stream; only on_tf writes to `tf`.
  ObservationStream(const DriverParams& p, tf2::BufferCore& tf, Hooks hooks);

  void on_scan(const sensor_msgs::LaserScan::ConstPtr& msg, const Now& now);
  void on_odom(const nav_msgs::Odometry::ConstPtr& msg, const Now& now);
  void on_detections(const geometry_msgs::PoseArray::ConstPtr& msg, const Now& now);
  // A /tf (is_static false) or /tf_static message from `authority` (its publisher). ROS time
  // going backwards (a restarted simulation clock) clears the buffer, as tf2_ros's listener does.
  void on_tf(const tf2_msgs::TFMessage& msg, bool is_static, const std::string& authority,
             const Now& now);
  // `base`: lookup(base_frame) at the latest time, taken by the caller (outside its lock).
  void on_goal(const geometry_msgs::PoseStamped::ConstPtr& msg, const std::optional<Pose2>& base,
               const Now& now);
  // The driver's timer tick (publish_rate): TF freshness from `base` (the latest pose), the goal
  // check, and a scan that waited long enough (wait_limit) goes out with the newest inputs.
  void on_tick(const std::optional<Pose2>& base, const Now& now);

  // Pose of `frame` in the map frame at time `at` when TF has it (a scan's own stamp: the grid is
  // centred where the robot was when the scan was taken, as in the core env), else at the latest
  // time; nullopt if unknown or non-finite. Thread-safe (reads only the TF buffer).
  std::optional<Pose2> lookup(const std::string& frame, const ros::Time& at = ros::Time(0)) const;

  bool goal_active() const { return goal_active_; }
  bool inputs_ok(const Now& now) const;  // goal active, scan, odometry and TF fresh
  double pose_yaw() const { return pose_yaw_; }  // newest heading from TF [rad]
  // ObsOrca::shield of a holonomic action answering observation `obs_seq` (model.shield).
  std::optional<pas::Vec2> shield(std::int64_t obs_seq, const pas::Vec2& pref) const {
    return obs_orca_.shield(obs_seq, pref);
  }
  std::int64_t observations() const { return obs_seq_; }
  std::int64_t episode_id() const { return episode_id_; }
  std::uint64_t bad_scans() const { return bad_scans_; }
  std::uint64_t bad_goals() const { return bad_goals_; }

  // A due scan waits this long [s] for the odometry and the TF of its stamp, then the newest
  // are used; for the detections of its stamp it waits detections_wait (DriverParams).
  static constexpr double kScanWait = 0.05;

 private:
  // Ends the episode (stop hook) when `base` is within goal_tolerance of the goal. Checked on
  // every scan and timer tick, not only at observations: at 2 m/s the robot moves 0.5 m per
  // 0.25 s time step and would pass through the tolerance between two observations.
  bool reached_goal(const Pose2& base, double steady);
  // The odometry, the TF and (while detections come) a PoseArray of the pending scan's stamp
  // or later are in.
  bool pending_ready(const Now& now) const;
  bool people_in(const Now& now) const;  // the pending scan's PoseArray is in, or none is coming
  // How long the pending scan may wait [s]: detections_wait while only its PoseArray is missing
  // or also missing, else kScanWait.
  double wait_limit(const Now& now) const;
  bool detections_live(const Now& now) const;  // a PoseArray came within detections_timeout
  // The fresh PoseArray whose stamp is nearest `stamp` (the earlier on a tie); nullptr if none.
  const geometry_msgs::PoseArray* detections_for(const ros::Time& stamp, const Now& now) const;
  void send_pending(const Now& now);
  void send_observation(const sensor_msgs::LaserScan& scan, const Pose2& base, const Pose2& laser,
                        const ScanData& data, double scan_receipt, const Now& now);

  // A scan due as an observation, waiting for the odometry and TF of its stamp.
  struct PendingScan {
    sensor_msgs::LaserScan::ConstPtr msg;
    ScanData data;
    double receipt;  // steady time [s]
  };

  const DriverParams& p_;
  tf2::BufferCore& tf_;
  ros::Time last_tf_receipt_;
  Hooks hooks_;
  ObservationStack stack_;
  ObsOrca obs_orca_;  // obs-orca's action of each observation; reset with every new goal
  std::vector<pas::Vec2> people_centres_;
  std::vector<float> beams_;
  std::vector<std::int16_t> static_ids_;  // per builder beam: >= 0 a static return
  std::vector<std::uint8_t> stack_buf_;
  pas_lcm::observation_t obs_;
  std::int64_t obs_seq_ = 0, episode_id_ = 0;
  bool goal_active_ = false;
  double goal_x_ = 0, goal_y_ = 0;
  ros::Time next_obs_due_;
  double last_scan_ = -1e9, last_odom_ = -1e9;
  ros::Time last_tf_stamp_;
  bool tf_ok_ = false;
  double pose_yaw_ = 0.0;
  nav_msgs::Odometry odom_;
  std::optional<PendingScan> pending_;
  // The newest PoseArrays with their receipt times [s, steady clock], oldest first.
  struct Detections {
    geometry_msgs::PoseArray::ConstPtr msg;
    double receipt;
  };
  std::deque<Detections> detections_;
  static constexpr std::size_t kDetectionsKept = 16;
  std::uint64_t bad_scans_ = 0, bad_goals_ = 0;
};

}  // namespace pas_ros
