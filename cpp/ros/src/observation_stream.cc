#include "pas_ros/observation_stream.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <ros/console.h>
#include <tf2/exceptions.h>

#include "pas_ros/cluster_detector.h"
#include "pas_ros/driver.h"
#include "pas_ros/lcm_guard.h"

namespace pas_ros {

namespace {

double yaw_of(const geometry_msgs::Quaternion& q) {
  return std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
}

bool finite_quat(const geometry_msgs::Quaternion& q) {
  return std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z) && std::isfinite(q.w);
}

}  // namespace

ObservationStream::ObservationStream(const DriverParams& p, tf2::BufferCore& tf, Hooks hooks)
    : p_(p),
      tf_(tf),
      hooks_(std::move(hooks)),
      stack_(p.grid, p.laser, p.grid_frames),
      obs_orca_(p.obs_orca_params()),
      beams_(p.laser.num_beams),
      static_ids_(p.laser.num_beams),
      stack_buf_(static_cast<std::size_t>(p.grid_frames) * p.grid.num_cells()) {}

std::optional<ObservationStream::Pose2> ObservationStream::lookup(const std::string& frame,
                                                                  const ros::Time& at) const {
  try {
    const ros::Time when =
        !at.isZero() && tf_.canTransform(p_.map_frame, frame, at) ? at : ros::Time(0);
    const auto t = tf_.lookupTransform(p_.map_frame, frame, when);
    const auto& tr = t.transform.translation;
    if (!std::isfinite(tr.x) || !std::isfinite(tr.y) || !finite_quat(t.transform.rotation))
      return std::nullopt;
    return Pose2{tr.x, tr.y, yaw_of(t.transform.rotation), t.header.stamp};
  } catch (const tf2::TransformException&) {
    return std::nullopt;
  }
}

// ---- inputs --------------------------------------------------------------------------------------

void ObservationStream::on_odom(const nav_msgs::Odometry::ConstPtr& msg, const Now& now) {
  const auto& tw = msg->twist.twist;
  if (!std::isfinite(tw.linear.x) || !std::isfinite(tw.linear.y) || !std::isfinite(tw.angular.z))
    return;  // not fresh: the odometry watchdog will stop the robot
  odom_ = *msg;
  last_odom_ = now.steady;
  if (pending_ && pending_ready(now)) send_pending(now);
}

void ObservationStream::on_tf(const tf2_msgs::TFMessage& msg, bool is_static,
                              const std::string& authority, const Now& now) {
  if (!last_tf_receipt_.isZero() && now.ros < last_tf_receipt_) {
    ROS_WARN("pas_driver: ROS time went back; clearing the TF buffer");
    tf_.clear();
  }
  last_tf_receipt_ = now.ros;
  for (const auto& t : msg.transforms) {
    try {
      tf_.setTransform(t, authority, is_static);
    } catch (const tf2::TransformException& e) {
      ROS_WARN_THROTTLE(5.0, "pas_driver: TF from %s rejected: %s", authority.c_str(), e.what());
    }
  }
  if (pending_ && pending_ready(now)) send_pending(now);
}

void ObservationStream::on_detections(const geometry_msgs::PoseArray::ConstPtr& msg,
                                      const Now& now) {
  detections_.push_back({msg, now.steady});
  if (detections_.size() > kDetectionsKept) detections_.pop_front();
  if (pending_ && pending_ready(now)) send_pending(now);
}

void ObservationStream::on_goal(const geometry_msgs::PoseStamped::ConstPtr& msg,
                                const std::optional<Pose2>& base, const Now& now) {
  const auto& pos = msg->pose.position;
  std::string why;
  const std::string& f = msg->header.frame_id;
  const std::string fr = !f.empty() && f[0] == '/' ? f.substr(1) : f;
  if (!std::isfinite(pos.x) || !std::isfinite(pos.y) || !std::isfinite(pos.z) ||
      !finite_quat(msg->pose.orientation))
    why = "non-finite";
  else if (fr.empty())  // ambiguous: a map goal, or one relative to the robot?
    why = "empty header.frame_id; give it as '" + p_.map_frame + "'";
  else if (fr != p_.map_frame)
    why = "frame '" + fr + "' is not " + p_.map_frame;
  if (why.empty() && base && std::hypot(pos.x - base->x, pos.y - base->y) > p_.max_goal_distance)
    why = "farther than max_goal_distance";
  if (why.empty() && !base && std::hypot(pos.x, pos.y) > 1e4) why = "absurdly far";
  if (!why.empty()) {
    ++bad_goals_;
    ROS_WARN("pas_driver: goal rejected (%s); keeping the current state", why.c_str());
    return;
  }
  goal_x_ = pos.x;
  goal_y_ = pos.y;
  goal_active_ = true;
  ++episode_id_;
  pending_.reset();
  stack_.reset();
  obs_orca_.reset();
  if (hooks_.stop) hooks_.stop(now.steady);  // the old goal's commands are void
  next_obs_due_ = ros::Time(0);
  ROS_INFO("pas_driver: new goal (%.2f, %.2f) in %s, episode %lld", goal_x_, goal_y_,
           p_.map_frame.c_str(), static_cast<long long>(episode_id_));
}

void ObservationStream::on_scan(const sensor_msgs::LaserScan::ConstPtr& msg, const Now& now) {
  ScanData s;
  s.angle_min = msg->angle_min;
  s.angle_increment = msg->angle_increment;
  s.range_min = msg->range_min;
  s.range_max = msg->range_max;
  s.ranges = msg->ranges;
  const std::string bad = check_scan(s, msg->angle_max);
  if (!bad.empty()) {
    ++bad_scans_;
    ROS_WARN_THROTTLE(5.0, "pas_driver: scan rejected (%s), %llu so far", bad.c_str(),
                      static_cast<unsigned long long>(bad_scans_));
    return;
  }
  last_scan_ = now.steady;
  if (!goal_active_) return;
  const auto base = lookup(p_.base_frame, msg->header.stamp);
  if (base && reached_goal(*base, now.steady)) return;
  // Observations every time_step on the scan clock: the first scan at or after the due time
  // (half a scan period early is on time).
  const double period = msg->scan_time > 0 && std::isfinite(msg->scan_time) ? msg->scan_time : 0.1;
  if (!next_obs_due_.isZero() && msg->header.stamp.toSec() < next_obs_due_.toSec() - period / 2)
    return;
  const auto laser = lookup(msg->header.frame_id, msg->header.stamp);
  if (!base || !laser) {
    ROS_WARN_THROTTLE(2.0, "pas_driver: no TF %s -> %s / %s", p_.map_frame.c_str(),
                      p_.base_frame.c_str(), msg->header.frame_id.c_str());
    return;
  }
  last_tf_stamp_ = base->stamp;
  tf_ok_ = true;
  pose_yaw_ = base->yaw;
  if (!inputs_ok(now)) return;  // stale odometry or TF: no observation, no command
  // Next due time: one period on; after a gap of more than a period, restart the schedule.
  const double t = msg->header.stamp.toSec();
  const double due = next_obs_due_.toSec();
  next_obs_due_ = ros::Time(next_obs_due_.isZero() || t - due > p_.time_step ? t + p_.time_step
                                                                            : due + p_.time_step);
  pending_ = PendingScan{msg, std::move(s), now.steady};
  // The observation is of the scan's instant: wait for the odometry (velocity), the TF (pose)
  // and the detections (people) of its stamp, which may arrive just after the scan: at most
  // kScanWait for the odometry and TF, detections_wait for the detections (then the newest are
  // used). Which of them came first then does not change the observation.
  if (pending_ready(now)) send_pending(now);
}

void ObservationStream::on_tick(const std::optional<Pose2>& base, const Now& now) {
  if (base) {
    last_tf_stamp_ = base->stamp;
    tf_ok_ = true;
    pose_yaw_ = base->yaw;
    reached_goal(*base, now.steady);
  }
  if (pending_ && now.steady - pending_->receipt > wait_limit(now)) send_pending(now);
}

bool ObservationStream::people_in(const Now& now) const {
  // A detector that has gone quiet is not waited for (the built-in detector takes over).
  return !detections_live(now) || detections_.back().msg->header.stamp >= pending_->msg->header.stamp;
}

double ObservationStream::wait_limit(const Now& now) const {
  return people_in(now) ? kScanWait : std::max(kScanWait, p_.detections_wait);
}

bool ObservationStream::pending_ready(const Now& now) const {
  const ros::Time& t = pending_->msg->header.stamp;
  return odom_.header.stamp >= t && people_in(now) &&
         tf_.canTransform(p_.map_frame, p_.base_frame, t) &&
         tf_.canTransform(p_.map_frame, pending_->msg->header.frame_id, t);
}

bool ObservationStream::detections_live(const Now& now) const {
  return !detections_.empty() && now.steady - detections_.back().receipt <= p_.detections_timeout;
}

const geometry_msgs::PoseArray* ObservationStream::detections_for(const ros::Time& stamp,
                                                                  const Now& now) const {
  const geometry_msgs::PoseArray* best = nullptr;
  double best_gap = 0.0;
  for (const Detections& d : detections_) {
    if (now.steady - d.receipt > p_.detections_timeout) continue;
    const double gap = std::abs((d.msg->header.stamp - stamp).toSec());
    if (!best || gap < best_gap) {
      best = d.msg.get();
      best_gap = gap;
    }
  }
  return best;
}

bool ObservationStream::reached_goal(const Pose2& base, double steady) {
  if (!goal_active_ || std::hypot(base.x - goal_x_, base.y - goal_y_) >= p_.goal_tolerance)
    return false;
  ROS_INFO("pas_driver: goal (%.2f, %.2f) reached", goal_x_, goal_y_);
  goal_active_ = false;
  if (hooks_.stop) hooks_.stop(steady);
  return true;
}

bool ObservationStream::inputs_ok(const Now& now) const {
  const bool tf_fresh = tf_ok_ && (now.ros - last_tf_stamp_).toSec() <= p_.tf_timeout;
  return goal_active_ && now.steady - last_scan_ <= p_.scan_timeout &&
         now.steady - last_odom_ <= p_.odom_timeout && tf_fresh;
}

// ---- output --------------------------------------------------------------------------------------

void ObservationStream::send_pending(const Now& now) {
  if (!pending_) return;
  const PendingScan p = std::move(*pending_);
  pending_.reset();
  if (!goal_active_) return;
  const auto base = lookup(p_.base_frame, p.msg->header.stamp);
  const auto laser = lookup(p.msg->header.frame_id, p.msg->header.stamp);
  if (base && laser) send_observation(*p.msg, *base, *laser, p.data, p.receipt, now);
}

void ObservationStream::send_observation(const sensor_msgs::LaserScan& scan, const Pose2& base,
                                         const Pose2& laser, const ScanData& data,
                                         double scan_receipt, const Now& now) {
  // The builder's beams are in the frame whose heading it is given: the laser's own for a
  // map-aligned grid (its axes are the map's whatever that heading), base_link's for a
  // heading-aligned one, whose axes are the robot's (the core's laser looks along the robot's
  // heading), with the scan turned by the laser's mounting yaw.
  const double heading = p_.grid.heading_aligned ? base.yaw : laser.yaw;
  resample_scan(data, p_.laser, std::remainder(laser.yaw - heading, pas::kTwoPi), beams_.data());
  // People: the fresh PoseArray nearest the scan's stamp, in the map frame, else the built-in
  // detector.
  std::vector<pas::Circle> people;
  if (const geometry_msgs::PoseArray* det = detections_for(scan.header.stamp, now)) {
    const auto df = lookup(det->header.frame_id, det->header.stamp);
    if (df) {
      const double c = std::cos(df->yaw), s = std::sin(df->yaw);
      for (const auto& ps : det->poses) {
        const double x = ps.position.x, y = ps.position.y;
        if (!std::isfinite(x) || !std::isfinite(y) || std::hypot(x, y) > 50.0) continue;
        people.push_back({pas::Vec2(df->x + c * x - s * y, df->y + s * x + c * y),
                          p_.person_radius});
      }
    }
  } else if (p_.builtin_detector) {
    const double c = std::cos(laser.yaw), s = std::sin(laser.yaw);
    for (const pas::Vec2& q : detect_people(data, p_.detector))
      people.push_back({pas::Vec2(laser.x + c * q.x() - s * q.y(), laser.y + s * q.x() + c * q.y()),
                        p_.person_radius});
  }
  // Every other return is static occupancy (walls, furniture, a person the detector missed):
  // classified where the laser is, painted by the core's rule on the grid centred on base_link.
  if (p_.static_returns)
    static_returns(p_.laser, pas::Vec2(laser.x, laser.y), heading, beams_.data(), people,
                   p_.person_return_margin, static_ids_.data());
  stack_.push(pas::Vec2(base.x, base.y), heading, beams_.data(), people,
              p_.static_returns ? static_ids_.data() : nullptr);
  stack_.copy_stack(stack_buf_.data());

  // Robot state: odometry twist (base_link) rotated into the map frame.
  const auto& tw = odom_.twist.twist;
  const double c = std::cos(base.yaw), s = std::sin(base.yaw);
  pas_lcm::observation_t& o = obs_;
  o.utime = static_cast<std::int64_t>(scan.header.stamp.toNSec() / 1000);
  o.seq = ++obs_seq_;
  o.schema_version = kSchemaVersion;
  o.episode_id = episode_id_;
  o.kinematics = p_.gate.unicycle ? 1 : 0;
  o.x = base.x;
  o.y = base.y;
  o.theta = base.yaw;
  o.vx = c * tw.linear.x - s * tw.linear.y;
  o.vy = s * tw.linear.x + c * tw.linear.y;
  o.v = tw.linear.x;
  o.omega = tw.angular.z;
  o.goal_x = goal_x_;
  o.goal_y = goal_y_;
  // obs-orca in this state, as the simulator's (CrowdEnv::orca_action): the robot's pose and
  // velocity as sent, the people of this grid with their tracked velocities, no walls.
  people_centres_.clear();
  for (const pas::Circle& c : people) people_centres_.push_back(c.center);
  const pas::Vec2 prior = obs_orca_.action(
      {pas::Vec2(base.x, base.y), pas::Vec2(o.vx, o.vy), base.yaw, tw.linear.x},
      pas::Vec2(goal_x_, goal_y_), people_centres_, scan.header.stamp.toSec(), o.seq);
  o.obs_orca_action[0] = prior.x();
  o.obs_orca_action[1] = prior.y();
  o.time_step = p_.time_step;
  o.resolution = p_.grid.resolution;
  o.num_frames = p_.grid_frames;
  o.rows = o.cols = p_.grid.size;
  o.num_cells = static_cast<std::int32_t>(stack_buf_.size());
  o.grid.assign(stack_buf_.begin(), stack_buf_.end());
  if (hooks_.observation)
    hooks_.observation(Observation{o, stack_.newest(), scan.header.stamp, scan_receipt}, now);
}

}  // namespace pas_ros
