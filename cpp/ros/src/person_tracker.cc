#include "pas_ros/person_tracker.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pas_ros {

void TrackerParams::validate() const {
  if (!(std::isfinite(gate) && gate > 0))
    throw std::invalid_argument("parameter tracker_gate > 0 m");
  if (!(std::isfinite(time_step) && time_step > 0))
    throw std::invalid_argument("parameter time_step > 0 s (the tracker's)");
}

PersonTracker::PersonTracker(const TrackerParams& p) : p_(p) { p_.validate(); }

void PersonTracker::reset() {
  prev_.clear();
  have_prev_ = false;
}

const std::vector<pas::Vec2>& PersonTracker::update(const std::vector<pas::Vec2>& centres,
                                                    double stamp) {
  const int n = static_cast<int>(centres.size());
  vel_.assign(n, pas::Vec2::Zero());
  match_.assign(n, -1);
  const double gap = stamp - prev_stamp_;
  if (have_prev_ && gap > 0 && gap <= 1.5 * p_.time_step) {
    pairs_.clear();
    for (int i = 0; i < static_cast<int>(prev_.size()); ++i)
      for (int j = 0; j < n; ++j) {
        const double d = (centres[j] - prev_[i]).norm();
        if (d <= p_.gate) pairs_.push_back({d, i, j});
      }
    std::sort(pairs_.begin(), pairs_.end(), [](const Pair& a, const Pair& b) {
      return a.dist != b.dist ? a.dist < b.dist : a.prev != b.prev ? a.prev < b.prev : a.cur < b.cur;
    });
    prev_used_.assign(prev_.size(), 0);
    for (const Pair& q : pairs_) {
      if (prev_used_[q.prev] || match_[q.cur] >= 0) continue;
      prev_used_[q.prev] = 1;
      match_[q.cur] = q.prev;
      // The simulator's expression (CrowdEnv::observe), so that the velocity is its bit for bit.
      vel_[q.cur] = pas::Vec2((centres[q.cur] - prev_[q.prev]) / p_.time_step);
    }
  }
  prev_ = centres;
  prev_stamp_ = stamp;
  have_prev_ = true;
  return vel_;
}

}  // namespace pas_ros
