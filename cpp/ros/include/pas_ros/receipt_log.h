// The driver's receipt log, and the order in which a replay feeds a bag's messages (no ROS,
// unit-tested).
//
// pas_driver publishes one sensor_msgs/TimeReference on ~receipts for every input message it
// hands to its ObservationStream and every timer tick, in the order it handled them
// (parameter publish_receipts):
//   header.seq    the receipt's number, counting from 1 at the driver's start
//   header.stamp  the ROS time the driver used as "now" for it
//   time_ref      the input message's own header.stamp (TF: its first transform's, 0 when it
//                 has none; a tick: 0)
//   source        the input: one of the names in `receipt` below
// The recorder and the driver are different subscribers: they can receive the inputs in another
// order and at other instants, and the driver's timer ticks when it ticks. A bag that holds the
// log replays as the driver ran: each receipt names its message in the bag by input and stamp,
// and the message is fed at the driver's time, in the driver's order; ticks come from the log.
//
// Times here are integer nanoseconds (ros::Time::toNSec), so that the plan is exact and needs no
// ROS headers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace pas_ros {

namespace receipt {
inline constexpr char kScan[] = "scan";
inline constexpr char kOdom[] = "odom";
inline constexpr char kDetections[] = "detections";
inline constexpr char kGoal[] = "goal";
inline constexpr char kTf[] = "tf";
inline constexpr char kTfStatic[] = "tf_static";
inline constexpr char kTick[] = "tick";
}  // namespace receipt

// One message of the bag, in the bag's order (the recorder's receipt order).
struct RecordedMessage {
  std::string input;     // a receipt input name (not tick); "" for a topic the driver ignores
  std::int64_t stamp;    // what a receipt names it by: its header.stamp (TF: as time_ref) [ns]
  std::int64_t time;     // the recorder's receipt time [ns]
};

// One receipt of the log, in the log's order.
struct Receipt {
  std::string input;     // a receipt input name
  std::int64_t stamp;    // time_ref [ns]
  std::int64_t time;     // the driver's receipt time, header.stamp [ns]
  std::uint32_t seq;     // header.seq
};

// What the replay does, in order: a recorded message or a timer tick, at `time` [ns] (both of
// the driver's clocks).
struct ReplayStep {
  static constexpr std::ptrdiff_t kTick = -1;
  std::ptrdiff_t message;  // index into the recorded messages, or kTick
  std::int64_t time;
};

struct ReplayPlan {
  bool from_receipts = false;  // the driver's order (true) or the bag's (false)
  std::vector<ReplayStep> steps;
  std::int64_t receipts = 0;          // in the log, ticks included
  std::int64_t ticks = 0;             // tick steps, from the log or synthetic
  std::int64_t receipts_before_log = 0;  // the driver's receipts before the log's first (seq)
  std::int64_t missed_receipts = 0;      // gaps in seq after the log's first: the recorder
                                         // dropped them, their messages are not fed
  // Receipts whose message is not in the bag (the recorder never got it), per input: those
  // while the input was recorded (between the first and the last receipt of the input that
  // found its message; all of them for an input none did) ...
  std::map<std::string, std::int64_t> unmatched;
  // ... and those from before the recorder's connection to the input was up, or after it
  // closed (not a gap in the recording).
  std::map<std::string, std::int64_t> before_recording, after_recording;
  // Recorded messages no receipt names that are fed before the log (see plan_from_receipts),
  // per input.
  std::map<std::string, std::int64_t> before_log;
  // Recorded messages no receipt names and not fed: the driver never got them, per input.
  std::map<std::string, std::int64_t> not_received;

  std::int64_t unmatched_total() const;
};

// Today's order for a bag without a log: every recorded message in the bag's order at its
// receipt time (those with input "" too: the caller skips them, but they advance the clock),
// and before each one the ticks of a timer of period `tick` [ns] started at the first message,
// at t0 + k * tick for every such instant before the message's time.
ReplayPlan plan_in_bag_order(const std::vector<RecordedMessage>& recorded, std::int64_t tick);

// The driver's order. Each receipt (but a tick) is matched to the first unused recorded message
// of the same input and stamp, and that message is fed at the receipt's time; a receipt with
// none is skipped and counted (in before_recording, after_recording or unmatched); each tick
// receipt is a tick. When the log begins
// after the driver's start (its first seq is above 1: the recorder subscribed late), the
// recorded messages no receipt names that were recorded or stamped before the log's first
// receipt are fed first, in the bag's order as plan_in_bag_order feeds them and each at most
// 1 ns before that receipt: the driver had them before its log reached the recorder (a latched
// /tf_static or goal can reach the recorder after the log did; its stamp tells). Every other
// recorded message no receipt names is counted in `not_received` and not fed. Without
// receipts: plan_in_bag_order.
ReplayPlan plan_from_receipts(const std::vector<RecordedMessage>& recorded,
                              const std::vector<Receipt>& receipts, std::int64_t tick);

}  // namespace pas_ros
