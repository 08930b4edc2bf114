// pas_replay: a rosbag of pas_driver's inputs -> the observations the driver makes of them.
//
//   pas_replay BAG OUT.lcmlog [--summary FILE.json] [--scan TOPIC] [--odom TOPIC]
//              [--detections TOPIC] [--goal TOPIC] [--receipts TOPIC] [_name:=value ...]
//
// The messages go to the driver's own ObservationStream (observation_stream.h); TF comes from
// the bag's /tf and /tf_static into a buffer with the driver's cache length. When the bag holds
// the driver's receipt log (~receipts, receipt_log.h), they go in the driver's order, each at
// the driver's receipt time as the steady clock and as ROS time, with the driver's timer ticks
// from the log: each receipt names its message by input and stamp (plan_from_receipts says how
// it is matched and what is counted when it is not). A bag without the log (recorded before the
// driver had one) replays as before: the recorder's order and receipt times, with the timer
// (publish_rate) ticking on that clock between them. Parameters are the driver's,
// given as rosrun gives them (`_model:=policy.ts _person_radius:=0.35`, typed as roscpp types
// them: int, else double, else true/false, else string) and read by DriverParams::read, so a
// model sets the grid as it does for pas_driver. Topics are found by type (LaserScan, Odometry,
// PoseArray, PoseStamped, and TimeReference for the log); --scan etc. name one when a bag holds
// several of a type.
//
// OUT.lcmlog: an LCM event log, one event per observation on the observation channel
// (PAS_OBSERVATION), the encoded observation_t, timestamped with the receipt time [us] of the
// message that completed it; written to OUT.lcmlog.tmp, then renamed. --summary: JSON (every
// value a string) of the topics used, the messages fed per topic, observations, episodes,
// rejected scans and goals, first and last receipt time [s], and the order: "receipts" with
// the log's counts (receipts, ticks, unmatched_receipts and by input, before_recording and
// after_recording by input, missed_receipts, receipts_before_log, before_log and not_received
// by input; see ReplayPlan), or "bag".
// Exit status 2 with one line on stderr for a bad argument, an unreadable bag or a refused
// parameter set.
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include <boost/lexical_cast.hpp>
#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>
#include <lcm/lcm-cpp.hpp>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/TimeReference.h>
#include <tf2_msgs/TFMessage.h>

#include "pas_ros/driver.h"
#include "pas_ros/observation_stream.h"
#include "pas_ros/receipt_log.h"

namespace {

using pas_ros::DriverParams;
using pas_ros::ObservationStream;
using pas_ros::RecordedMessage;
using pas_ros::ReplayPlan;
using pas_ros::ReplayStep;
namespace receipt = pas_ros::receipt;

// rosrun-style `_name:=value` parameters, typed and read back as roscpp does (ros::param::init
// and ros::param::get): a double is read as int by rounding, an int as double; bool and string
// only as themselves.
class ArgSource : public DriverParams::Source {
 public:
  void set(const std::string& key, const std::string& text) {
    try {
      values_[key] = boost::lexical_cast<std::int32_t>(text);
      return;
    } catch (const boost::bad_lexical_cast&) {
    }
    try {
      values_[key] = boost::lexical_cast<double>(text);
      return;
    } catch (const boost::bad_lexical_cast&) {
    }
    if (text == "true" || text == "True" || text == "TRUE")
      values_[key] = true;
    else if (text == "false" || text == "False" || text == "FALSE")
      values_[key] = false;
    else
      values_[key] = text;
  }
  bool has(const std::string& key) const override { return values_.count(key) > 0; }
  void get(const std::string& key, std::string& v) const override { take<std::string>(key, v); }
  void get(const std::string& key, bool& v) const override { take<bool>(key, v); }
  void get(const std::string& key, double& v) const override {
    if (!take<double>(key, v)) {
      std::int32_t i;
      if (take<std::int32_t>(key, i)) v = i;
    }
  }
  void get(const std::string& key, int& v) const override {
    std::int32_t i;
    double d;
    if (take<std::int32_t>(key, i))
      v = i;
    else if (take<double>(key, d))
      v = static_cast<int>(std::fmod(d, 1.0) < 0.5 ? std::floor(d) : std::ceil(d));
  }

 private:
  template <class T, class U>
  bool take(const std::string& key, U& out) const {
    const auto it = values_.find(key);
    if (it == values_.end() || !std::holds_alternative<T>(it->second)) return false;
    out = std::get<T>(it->second);
    return true;
  }
  std::map<std::string, std::variant<std::int32_t, double, bool, std::string>> values_;
};

struct Args {
  std::string bag, out, summary;
  // role (scan, odom, detections, goal, receipts) -> topic
  std::map<std::string, std::string> topic;
  ArgSource params;
};

Args parse_args(int argc, char** argv) {
  Args a;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    const auto assign = s.find(":=");
    if (s.size() > 1 && s[0] == '_' && assign != std::string::npos) {
      a.params.set(s.substr(1, assign - 1), s.substr(assign + 2));
    } else if (s.rfind("--", 0) == 0) {
      const std::string key = s.substr(2);
      if (i + 1 >= argc) throw std::invalid_argument(s + " needs a value");
      if (key == "summary")
        a.summary = argv[++i];
      else if (key == "scan" || key == "odom" || key == "detections" || key == "goal" ||
               key == "receipts")
        a.topic[key] = argv[++i];
      else
        throw std::invalid_argument("unknown option " + s);
    } else {
      positional.push_back(s);
    }
  }
  if (positional.size() != 2)
    throw std::invalid_argument("usage: pas_replay BAG OUT.lcmlog [--summary FILE] [--scan T] "
                                "[--odom T] [--detections T] [--goal T] [--receipts T] "
                                "[_name:=value ...]");
  a.bag = positional[0];
  a.out = positional[1];
  return a;
}

// role -> topic: the one topic of the role's type, unless named.
std::map<std::string, std::string> assign_topics(rosbag::View& view,
                                                 std::map<std::string, std::string> named) {
  const std::map<std::string, std::string> role_of_type = {
      {"sensor_msgs/LaserScan", "scan"},
      {"nav_msgs/Odometry", "odom"},
      {"geometry_msgs/PoseArray", "detections"},
      {"geometry_msgs/PoseStamped", "goal"},
      {"sensor_msgs/TimeReference", "receipts"}};
  std::map<std::string, std::set<std::string>> found;
  for (const rosbag::ConnectionInfo* c : view.getConnections()) {
    const auto it = role_of_type.find(c->datatype);
    if (it != role_of_type.end()) found[it->second].insert(c->topic);
  }
  for (const auto& [role, topics] : found) {
    if (named.count(role)) continue;
    if (topics.size() > 1) {
      std::string list;
      for (const auto& t : topics) list += " " + t;
      throw std::invalid_argument("the bag has several " + role + " topics (" + list.substr(1) +
                                  "); name one with --" + role);
    }
    named[role] = *topics.begin();
  }
  return named;
}

// The message as T; std::invalid_argument when the topic holds another type.
template <class T>
boost::shared_ptr<T> as(const rosbag::MessageInstance& m) {
  auto msg = m.instantiate<T>();
  if (!msg)
    throw std::invalid_argument(m.getTopic() + " holds " + m.getDataType() + ", not " +
                                ros::message_traits::DataType<T>::value());
  return msg;
}

// What a receipt names a recorded message by (receipt_log.h): its header.stamp, a TF message's
// first transform's.
std::int64_t stamp_of(const rosbag::MessageInstance& m, const std::string& input) {
  ros::Time t;
  if (input == receipt::kTf || input == receipt::kTfStatic) {
    const auto msg = as<tf2_msgs::TFMessage>(m);
    if (!msg->transforms.empty()) t = msg->transforms.front().header.stamp;
  } else if (input == receipt::kScan) {
    t = as<sensor_msgs::LaserScan>(m)->header.stamp;
  } else if (input == receipt::kOdom) {
    t = as<nav_msgs::Odometry>(m)->header.stamp;
  } else if (input == receipt::kDetections) {
    t = as<geometry_msgs::PoseArray>(m)->header.stamp;
  } else if (input == receipt::kGoal) {
    t = as<geometry_msgs::PoseStamped>(m)->header.stamp;
  }
  return static_cast<std::int64_t>(t.toNSec());
}

void put_counts(boost::property_tree::ptree& sum, const std::string& key,
                const std::map<std::string, std::int64_t>& counts) {
  boost::property_tree::ptree child;
  for (const auto& [name, n] : counts)
    child.push_back({name, boost::property_tree::ptree(std::to_string(n))});
  sum.add_child(key, child);
}

int run(const Args& args) {
  const DriverParams p = DriverParams::read(args.params);
  rosbag::Bag bag(args.bag, rosbag::bagmode::Read);
  rosbag::View view(bag);
  const auto topics = assign_topics(view, args.topic);
  std::map<std::string, std::string> role_by_topic;
  for (const auto& [role, topic] : topics) role_by_topic[topic] = role;

  // The bag: the recorded inputs (every other topic too, as input "": it moves the clock of a
  // replay in the bag's order) and the driver's receipt log.
  std::vector<rosbag::MessageInstance> messages;
  std::vector<RecordedMessage> recorded;
  std::vector<pas_ros::Receipt> receipts;
  for (const rosbag::MessageInstance& m : view) {
    const std::string& topic = m.getTopic();
    const auto role = role_by_topic.find(topic);
    if (role != role_by_topic.end() && role->second == "receipts") {
      const auto r = as<sensor_msgs::TimeReference>(m);
      receipts.push_back({r->source, static_cast<std::int64_t>(r->time_ref.toNSec()),
                          static_cast<std::int64_t>(r->header.stamp.toNSec()), r->header.seq});
      continue;
    }
    std::string input;
    if (topic == "/tf" || topic == "/tf_static")
      input = topic == "/tf" ? receipt::kTf : receipt::kTfStatic;
    else if (role != role_by_topic.end())
      input = role->second;
    recorded.push_back({input, input.empty() ? 0 : stamp_of(m, input),
                        static_cast<std::int64_t>(m.getTime().toNSec())});
    messages.push_back(m);
  }
  const ReplayPlan plan = pas_ros::plan_from_receipts(
      recorded, receipts, ros::Duration(1.0 / p.publish_rate).toNSec());

  const std::string tmp = args.out + ".tmp";
  std::int64_t written = 0;
  std::map<std::string, std::int64_t> counts;
  tf2::BufferCore tf;  // the default cache length, as pas_driver's
  {
    lcm::LogFile log(tmp, "w");
    if (!log.good()) throw std::runtime_error("cannot write " + tmp);
    std::vector<std::uint8_t> buf;
    ros::Time now_ros;
    ObservationStream::Hooks hooks;
    hooks.observation = [&](const ObservationStream::Observation& ob,
                            const ObservationStream::Now&) {
      buf.resize(ob.msg.getEncodedSize());
      ob.msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
      lcm::LogEvent ev{};
      ev.timestamp = static_cast<std::int64_t>(now_ros.toNSec() / 1000);
      ev.channel = p.observation_channel;
      ev.datalen = static_cast<std::int32_t>(buf.size());
      ev.data = buf.data();
      if (log.writeEvent(&ev) != 0) throw std::runtime_error("cannot write " + tmp);
      ++written;
    };
    ObservationStream stream(p, tf, hooks);
    ros::Time::init();
    ros::Time t0;
    // Both of the driver's clocks are the step's time here.
    auto at = [&](const ros::Time& t) {
      now_ros = t;
      ros::Time::setNow(t);  // rosconsole's throttled lines run on the replay's clock too
      return ObservationStream::Now{(t - t0).toSec(), t};
    };
    for (const ReplayStep& step : plan.steps) {
      ros::Time t;
      t.fromNSec(static_cast<std::uint64_t>(step.time));
      if (t0.isZero()) t0 = t;
      const auto now = at(t);
      if (step.message == ReplayStep::kTick) {
        stream.on_tick(stream.lookup(p.base_frame), now);
        continue;
      }
      const rosbag::MessageInstance& m = messages[step.message];
      const std::string& input = recorded[step.message].input;
      if (input.empty()) continue;
      ++counts[m.getTopic()];
      if (input == receipt::kTf || input == receipt::kTfStatic)
        stream.on_tf(*as<tf2_msgs::TFMessage>(m), input == receipt::kTfStatic, m.getCallerId(),
                     now);
      else if (input == receipt::kScan)
        stream.on_scan(as<sensor_msgs::LaserScan>(m), now);
      else if (input == receipt::kOdom)
        stream.on_odom(as<nav_msgs::Odometry>(m), now);
      else if (input == receipt::kDetections)
        stream.on_detections(as<geometry_msgs::PoseArray>(m), now);
      else
        stream.on_goal(as<geometry_msgs::PoseStamped>(m), stream.lookup(p.base_frame), now);
    }
    if (!args.summary.empty()) {
      namespace pt = boost::property_tree;
      pt::ptree sum, by_role, by_topic;
      const double first = plan.steps.empty() ? 0.0 : plan.steps.front().time * 1e-9;
      const double last = plan.steps.empty() ? 0.0 : plan.steps.back().time * 1e-9;
      sum.put("bag", args.bag);
      sum.put("observations", written);
      sum.put("episodes", stream.episode_id());
      sum.put("bad_scans", stream.bad_scans());
      sum.put("bad_goals", stream.bad_goals());
      sum.put("first_receipt", std::to_string(first));
      sum.put("last_receipt", std::to_string(last));
      for (const auto& [role, topic] : topics) by_role.push_back({role, pt::ptree(topic)});
      for (const auto& [topic, n] : counts)
        by_topic.push_back({topic, pt::ptree(std::to_string(n))});
      sum.add_child("topics", by_role);
      sum.add_child("messages", by_topic);
      sum.put("order", plan.from_receipts ? "receipts" : "bag");
      if (plan.from_receipts) {
        sum.put("receipts", plan.receipts);
        sum.put("ticks", plan.ticks);
        sum.put("unmatched_receipts", plan.unmatched_total());
        put_counts(sum, "unmatched_receipts_by_input", plan.unmatched);
        put_counts(sum, "before_recording", plan.before_recording);
        put_counts(sum, "after_recording", plan.after_recording);
        sum.put("missed_receipts", plan.missed_receipts);
        sum.put("receipts_before_log", plan.receipts_before_log);
        put_counts(sum, "before_log", plan.before_log);
        put_counts(sum, "not_received", plan.not_received);
      }
      pt::write_json(args.summary, sum);  // every value a string
    }
  }
  if (std::rename(tmp.c_str(), args.out.c_str()) != 0)
    throw std::runtime_error("cannot rename " + tmp + " to " + args.out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse_args(argc, argv));
  } catch (const std::exception& e) {  // rosbag::BagException, bad parameters, I/O
    std::cerr << "pas_replay: " << e.what() << std::endl;
    return 2;
  }
}
