#include "pas_ros/person_tracker.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace pas_ros {

void TrackerParams::validate() const {
  if (!(std::isfinite(gate) && gate > 0))
    throw std::invalid_argument("parameter tracker_gate > 0 m");
  if (!(std::isfinite(time_step) && time_step > 0))
    throw std::invalid_argument("parameter time_step > 0 s (the tracker's)");
  try {
    filter.validate();
  } catch (const std::invalid_argument& e) {  // the driver's names: tracker_alpha, ...
    std::string what = e.what();
    const std::string::size_type at = what.find("tracker.");
    if (at != std::string::npos) what.replace(at, 8, "parameter tracker_");
    throw std::invalid_argument(what);
  }
}

PersonTracker::PersonTracker(const TrackerParams& p) : p_(p) { p_.validate(); }

void PersonTracker::reset() {
  tracks_.clear();
  step_ = -1;
}

const std::vector<pas::Vec2>& PersonTracker::update(const std::vector<pas::Vec2>& centres,
                                                    double stamp) {
  const int n = static_cast<int>(centres.size());
  vel_.assign(n, pas::Vec2::Zero());
  match_.assign(n, -1);
  const double gap = stamp - prev_stamp_;
  if (step_ < 0) {
    step_ = 0;
  } else if (!(gap > 0)) {  // time went back or stood still: nobody is continued
    tracks_.clear();
    ++step_;
  } else {
    // (capped: after a day without observations every track is long gone anyway)
    step_ += gap <= 1.5 * p_.time_step
                 ? 1
                 : static_cast<int>(std::lround(std::min(gap / p_.time_step, 1e6)));
  }
  pairs_.clear();
  for (int i = 0; i < static_cast<int>(tracks_.size()); ++i) {
    if (!pas::continues(tracks_[i], step_, p_.filter)) continue;
    // Where the track would have been one observation ago (its own position after a gap of one).
    const pas::PersonTrack& t = tracks_[i];
    const pas::Vec2 at = t.position + t.velocity * ((step_ - t.step - 1) * p_.time_step);
    for (int j = 0; j < n; ++j) {
      const double d = (centres[j] - at).norm();
      if (d <= p_.gate) pairs_.push_back({d, i, j});
    }
  }
  std::sort(pairs_.begin(), pairs_.end(), [](const Pair& a, const Pair& b) {
    return a.dist != b.dist ? a.dist < b.dist : a.prev != b.prev ? a.prev < b.prev : a.cur < b.cur;
  });
  prev_used_.assign(tracks_.size(), 0);
  for (const Pair& q : pairs_) {
    if (prev_used_[q.prev] || match_[q.cur] >= 0) continue;
    prev_used_[q.prev] = 1;
    match_[q.cur] = q.prev;
  }
  next_.clear();
  for (int j = 0; j < n; ++j) {
    pas::PersonTrack t = match_[j] >= 0 ? tracks_[match_[j]] : pas::PersonTrack{};
    vel_[j] = pas::track_update(t, centres[j], step_, p_.time_step, p_.filter);
    next_.push_back(t);
  }
  for (int i = 0; i < static_cast<int>(tracks_.size()); ++i)  // kept for a later detection
    if (!prev_used_[i] && pas::continues(tracks_[i], step_ + 1, p_.filter))
      next_.push_back(tracks_[i]);
  tracks_.swap(next_);
  prev_stamp_ = stamp;
  return vel_;
}

}  // namespace pas_ros
