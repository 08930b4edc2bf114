// plan_from_receipts and plan_in_bag_order on hand-made bags and receipt logs (times in ns): the
// log decides the order, the times and the ticks; what it cannot match is counted.
#include "pas_ros/receipt_log.h"

#include <utility>
#include <vector>

#include <gtest/gtest.h>

using pas_ros::plan_from_receipts;
using pas_ros::plan_in_bag_order;
using pas_ros::Receipt;
using pas_ros::RecordedMessage;
using pas_ros::ReplayPlan;
using pas_ros::ReplayStep;

namespace {

constexpr std::int64_t kTickNs = 50;
constexpr std::ptrdiff_t kTick = ReplayStep::kTick;
using Steps = std::vector<std::pair<std::ptrdiff_t, std::int64_t>>;  // (message or kTick, time)

Steps steps(const ReplayPlan& p) {
  Steps out;
  for (const ReplayStep& s : p.steps) out.emplace_back(s.message, s.time);
  return out;
}

using Counts = std::map<std::string, std::int64_t>;

}  // namespace

TEST(ReceiptLog, BagOrderTicksStrictlyBeforeEachMessage) {
  // Ticks at t0 + k * tick before each message; a topic the driver ignores ("") is a step too.
  const std::vector<RecordedMessage> bag = {
      {"scan", 0, 0}, {"", 0, 120}, {"odom", 5, 150}, {"tf", 5, 151}};
  const ReplayPlan p = plan_in_bag_order(bag, kTickNs);
  EXPECT_FALSE(p.from_receipts);
  EXPECT_EQ(steps(p), (Steps{{0, 0}, {kTick, 50}, {kTick, 100}, {1, 120}, {2, 150},
                             {kTick, 150}, {3, 151}}));
  EXPECT_EQ(p.ticks, 3);
}

TEST(ReceiptLog, NoReceiptsIsTheBagOrder) {
  const std::vector<RecordedMessage> bag = {{"scan", 0, 0}, {"odom", 0, 70}};
  const ReplayPlan p = plan_from_receipts(bag, {}, kTickNs);
  EXPECT_FALSE(p.from_receipts);
  EXPECT_EQ(steps(p), steps(plan_in_bag_order(bag, kTickNs)));
}

TEST(ReceiptLog, TheDriversOrderTimesAndTicks) {
  // The recorder got scan, detections, odom; the driver odom, a tick, detections, scan, later.
  const std::vector<RecordedMessage> bag = {
      {"scan", 1000, 1003}, {"detections", 1000, 1004}, {"odom", 1000, 1005}};
  const std::vector<Receipt> log = {{"odom", 1000, 1010, 1},
                                    {"tick", 0, 1011, 2},
                                    {"detections", 1000, 1012, 3},
                                    {"scan", 1000, 1013, 4}};
  const ReplayPlan p = plan_from_receipts(bag, log, kTickNs);
  EXPECT_TRUE(p.from_receipts);
  EXPECT_EQ(steps(p), (Steps{{2, 1010}, {kTick, 1011}, {1, 1012}, {0, 1013}}));
  EXPECT_EQ(p.receipts, 4);
  EXPECT_EQ(p.ticks, 1);
  EXPECT_EQ(p.unmatched_total(), 0);
  EXPECT_EQ(p.receipts_before_log, 0);
  EXPECT_EQ(p.missed_receipts, 0);
  EXPECT_TRUE(p.before_log.empty());
  EXPECT_TRUE(p.not_received.empty());
}

TEST(ReceiptLog, SameInputAndStampTakesTheFirstUnused) {
  // Two TF publishers with the same stamp, recorded in one order; the stamp of another input
  // does not match, and a third TF receipt of that stamp finds none (the recorder had closed).
  const std::vector<RecordedMessage> bag = {
      {"tf", 500, 501}, {"odom", 500, 502}, {"tf", 500, 503}};
  const std::vector<Receipt> log = {
      {"tf", 500, 510, 1}, {"odom", 500, 511, 2}, {"tf", 500, 512, 3}, {"tf", 500, 513, 4}};
  const ReplayPlan p = plan_from_receipts(bag, log, kTickNs);
  EXPECT_EQ(steps(p), (Steps{{0, 510}, {1, 511}, {2, 512}}));
  EXPECT_EQ(p.after_recording, (Counts{{"tf", 1}}));
  EXPECT_TRUE(p.unmatched.empty());
}

TEST(ReceiptLog, CountsWhatEachSideMissed) {
  // A scan the recorder never got (a receipt without its message), and an odometry message the
  // driver never got (dropped from its queue): neither is fed.
  const std::vector<RecordedMessage> bag = {{"scan", 100, 101}, {"odom", 100, 102},
                                            {"odom", 150, 152}, {"odom", 200, 202},
                                            {"scan", 300, 301}};
  const std::vector<Receipt> log = {{"scan", 100, 103, 1},
                                    {"odom", 100, 104, 2},
                                    {"scan", 200, 203, 3},
                                    {"odom", 200, 204, 4},
                                    {"scan", 300, 303, 5}};
  const ReplayPlan p = plan_from_receipts(bag, log, kTickNs);
  EXPECT_EQ(steps(p), (Steps{{0, 103}, {1, 104}, {3, 204}, {4, 303}}));
  EXPECT_EQ(p.unmatched, (Counts{{"scan", 1}}));
  EXPECT_EQ(p.not_received, (Counts{{"odom", 1}}));
  EXPECT_TRUE(p.before_log.empty());
}

TEST(ReceiptLog, ReceiptsOutsideAnInputsRecordingAreNotGaps) {
  // The recorder's scan connection came up after its receipt connection and closed before it:
  // the first and last scan receipts have no message; one in between is a gap. No detections
  // were recorded at all: each of their receipts is a gap.
  const std::vector<RecordedMessage> bag = {
      {"scan", 200, 201}, {"scan", 400, 401}, {"tf", 450, 451}};
  const std::vector<Receipt> log = {{"scan", 100, 102, 1},       {"scan", 200, 202, 2},
                                    {"detections", 200, 203, 3}, {"scan", 300, 302, 4},
                                    {"scan", 400, 402, 5},       {"tf", 450, 452, 6},
                                    {"scan", 500, 502, 7}};
  const ReplayPlan p = plan_from_receipts(bag, log, kTickNs);
  EXPECT_EQ(steps(p), (Steps{{0, 202}, {1, 402}, {2, 452}}));
  EXPECT_EQ(p.before_recording, (Counts{{"scan", 1}}));
  EXPECT_EQ(p.after_recording, (Counts{{"scan", 1}}));
  EXPECT_EQ(p.unmatched, (Counts{{"detections", 1}, {"scan", 1}}));
}

TEST(ReceiptLog, ALateLogGetsTheEarlierMessagesFirst) {
  // The recorder's first receipt is the driver's fifth, at 300. Before it, in the bag's order:
  // a scan recorded before 300, and the latched /tf_static, recorded after 300 but stamped at
  // 1, at most 1 ns before the log; a scan stamped and recorded after 300 that no receipt names
  // was never the driver's.
  const std::vector<RecordedMessage> bag = {{"scan", 200, 210},
                                            {"odom", 300, 305},
                                            {"tf_static", 1, 320},
                                            {"scan", 400, 410}};
  const std::vector<Receipt> log = {{"tick", 0, 300, 5}, {"odom", 300, 306, 6}};
  const ReplayPlan p = plan_from_receipts(bag, log, kTickNs);
  EXPECT_EQ(steps(p), (Steps{{0, 210}, {kTick, 260}, {2, 299}, {kTick, 300}, {1, 306}}));
  EXPECT_EQ(p.receipts_before_log, 4);
  EXPECT_EQ(p.before_log, (Counts{{"scan", 1}, {"tf_static", 1}}));
  EXPECT_EQ(p.not_received, (Counts{{"scan", 1}}));
  EXPECT_EQ(p.ticks, 2);
}

TEST(ReceiptLog, AFullLogFeedsNothingUnnamed) {
  // The log starts at the driver's first receipt: what it does not name, the driver never got.
  const std::vector<RecordedMessage> bag = {{"scan", 200, 210}, {"odom", 300, 305}};
  const std::vector<Receipt> log = {{"odom", 300, 306, 1}};
  const ReplayPlan p = plan_from_receipts(bag, log, kTickNs);
  EXPECT_EQ(steps(p), (Steps{{1, 306}}));
  EXPECT_EQ(p.not_received, (Counts{{"scan", 1}}));
}

TEST(ReceiptLog, SeqGapsAreMissedReceiptsAndARestartIsNot) {
  // 1, 2, then 5: two receipts the recorder dropped; then a restarted driver from 1.
  std::vector<Receipt> log;
  for (std::uint32_t s : {1u, 2u, 5u, 6u, 1u, 2u}) log.push_back({"tick", 0, 100 + s, s});
  const ReplayPlan p = plan_from_receipts({}, log, kTickNs);
  EXPECT_EQ(p.missed_receipts, 2);
  EXPECT_EQ(p.receipts_before_log, 0);
  EXPECT_EQ(p.ticks, 6);
}
