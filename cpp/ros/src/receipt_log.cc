#include "pas_ros/receipt_log.h"

#include <algorithm>
#include <deque>
#include <utility>

namespace pas_ros {

std::int64_t ReplayPlan::unmatched_total() const {
  std::int64_t n = 0;
  for (const auto& [input, count] : unmatched) n += count;
  return n;
}

namespace {

// plan_in_bag_order's steps for the messages `which` (indices into `recorded`, in bag order),
// each at its time but no later than `ceiling`.
void bag_order_steps(const std::vector<RecordedMessage>& recorded,
                     const std::vector<std::size_t>& which, std::int64_t tick,
                     std::int64_t ceiling, ReplayPlan& plan) {
  std::int64_t next_tick = 0;
  for (std::size_t k = 0; k < which.size(); ++k) {
    const std::int64_t t = std::min(recorded[which[k]].time, ceiling);
    if (k == 0) next_tick = t + tick;
    for (; next_tick < t; next_tick += tick) {
      plan.steps.push_back({ReplayStep::kTick, next_tick});
      ++plan.ticks;
    }
    plan.steps.push_back({static_cast<std::ptrdiff_t>(which[k]), t});
  }
}

}  // namespace

ReplayPlan plan_in_bag_order(const std::vector<RecordedMessage>& recorded, std::int64_t tick) {
  ReplayPlan plan;
  std::vector<std::size_t> all(recorded.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  bag_order_steps(recorded, all, tick, INT64_MAX, plan);
  return plan;
}

ReplayPlan plan_from_receipts(const std::vector<RecordedMessage>& recorded,
                              const std::vector<Receipt>& receipts, std::int64_t tick) {
  if (receipts.empty()) return plan_in_bag_order(recorded, tick);
  ReplayPlan plan;
  plan.from_receipts = true;
  plan.receipts = static_cast<std::int64_t>(receipts.size());

  // (input, stamp) -> the recorded messages of that name not yet used, in bag order.
  std::map<std::pair<std::string, std::int64_t>, std::deque<std::size_t>> unused;
  for (std::size_t i = 0; i < recorded.size(); ++i)
    if (!recorded[i].input.empty()) unused[{recorded[i].input, recorded[i].stamp}].push_back(i);

  std::vector<bool> used(recorded.size(), false);
  // Per receipt: its recorded message, or kTick, or kNone when the bag has none.
  constexpr std::ptrdiff_t kNone = -2;
  std::vector<std::ptrdiff_t> match(receipts.size(), kNone);
  // Per input: the first and last receipt that found its message.
  std::map<std::string, std::pair<std::size_t, std::size_t>> recorded_span;
  std::uint32_t last_seq = 0;
  for (std::size_t k = 0; k < receipts.size(); ++k) {
    const Receipt& r = receipts[k];
    // seq counts from 1 at each driver start: a jump is receipts the recorder dropped, a fall a
    // restarted driver (whose first ones may be missing too).
    if (k == 0 || r.seq <= last_seq) {
      (k == 0 ? plan.receipts_before_log : plan.missed_receipts) += r.seq > 0 ? r.seq - 1 : 0;
    } else {
      plan.missed_receipts += r.seq - last_seq - 1;
    }
    last_seq = r.seq;
    if (r.input == receipt::kTick) {
      match[k] = ReplayStep::kTick;
      ++plan.ticks;
      continue;
    }
    const auto it = unused.find({r.input, r.stamp});
    if (it == unused.end() || it->second.empty()) continue;
    const std::size_t i = it->second.front();
    it->second.pop_front();
    used[i] = true;
    match[k] = static_cast<std::ptrdiff_t>(i);
    const auto span = recorded_span.try_emplace(r.input, k, k);
    span.first->second.second = k;
  }
  std::vector<ReplayStep> log_steps;
  log_steps.reserve(receipts.size());
  for (std::size_t k = 0; k < receipts.size(); ++k) {
    if (match[k] != kNone) {
      log_steps.push_back({match[k], receipts[k].time});
      continue;
    }
    const std::string& input = receipts[k].input;
    const auto span = recorded_span.find(input);
    if (span != recorded_span.end() && k < span->second.first)
      ++plan.before_recording[input];
    else if (span != recorded_span.end() && k > span->second.second)
      ++plan.after_recording[input];
    else
      ++plan.unmatched[input];
  }

  const std::int64_t log_start = receipts.front().time;
  std::vector<std::size_t> before;
  for (std::size_t i = 0; i < recorded.size(); ++i) {
    const RecordedMessage& m = recorded[i];
    if (used[i] || m.input.empty()) continue;
    if (plan.receipts_before_log > 0 && (m.time < log_start || m.stamp < log_start)) {
      before.push_back(i);
      ++plan.before_log[m.input];
    } else {
      ++plan.not_received[m.input];
    }
  }
  bag_order_steps(recorded, before, tick, log_start - 1, plan);
  plan.steps.insert(plan.steps.end(), log_steps.begin(), log_steps.end());
  return plan;
}

}  // namespace pas_ros
