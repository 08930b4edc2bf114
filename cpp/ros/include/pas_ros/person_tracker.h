// Velocities of detected people from one observation to the next, the way the simulator's
// tracker gives them to obs-orca (CrowdEnv::observe): a person detected in this observation and
// in the one before moves at (centre now - centre then) / time_step; a person seen for the first
// time, or after a gap, stands still (zero). The simulator knows who is who; the robot does not,
// so detections are associated here: greedy nearest neighbour over all pairs (previous, current)
// no farther apart than `gate`, shortest first (ties by index), each detection used once. No
// ROS, unit-tested.
//
// The association is right whenever every person's own step is shorter than the distance from
// their previous position to anyone else's current one and within the gate: the usual case, as
// people's bodies keep their centres >= 0.6 m apart while a person walks 0.375 m per 0.25 s at
// 1.5 m/s. It fails when people pass close and fast, or when one leaves the view as another
// enters it within the gate (the simulator would give the newcomer zero).
#pragma once

#include <vector>

#include "pas/geometry.h"

namespace pas_ros {

struct TrackerParams {
  // A detection is matched only to one of the observation before within this distance [m], > 0.
  // 0.75 m: twice the step of the fastest simulated human (human_speed_max 1.5 m/s for 0.25 s),
  // the factor for a detector's position error and a person walking faster.
  double gate = 0.75;
  // [s] the observations' spacing, > 0: velocities are displacement / time_step, as in the
  // simulator, whose steps are exactly this apart (the driver's observations are time_step apart
  // on the scan clock, to within half a scan period).
  double time_step = 0.25;
  void validate() const;  // throws std::invalid_argument naming the parameter
};

class PersonTracker {
 public:
  explicit PersonTracker(const TrackerParams& p);

  // Forgets everyone: the next update sees only first sightings (a new episode, as the
  // simulator's first observation of an episode).
  void reset();

  // The detections of one observation (centres [m], map frame), made from the scan of `stamp`
  // [s]; returns their velocities [m/s] in the same order. The previous update counts as the
  // observation before when its stamp lies (0, 1.5 time_step] before this one; otherwise (a
  // skipped observation, time going back) nobody is matched.
  const std::vector<pas::Vec2>& update(const std::vector<pas::Vec2>& centres, double stamp);

  // Per detection of the last update: the index of its match among the previous update's
  // detections, -1 for none.
  const std::vector<int>& matches() const { return match_; }
  // The velocities the last update returned.
  const std::vector<pas::Vec2>& velocities() const { return vel_; }

 private:
  struct Pair {
    double dist;
    int prev, cur;
  };
  TrackerParams p_;
  std::vector<pas::Vec2> prev_;  // the previous update's centres
  double prev_stamp_ = 0.0;
  bool have_prev_ = false;
  std::vector<pas::Vec2> vel_;
  std::vector<int> match_;
  std::vector<Pair> pairs_;
  std::vector<char> prev_used_;
};

}  // namespace pas_ros
