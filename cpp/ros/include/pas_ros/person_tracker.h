// Velocities of detected people from one observation to the next, the way the simulator's
// tracker gives them to obs-orca (CrowdEnv::observe, pas/tracker.h): each detection that continues
// a track is given to pas::track_update, the simulator's own update, so that with the same
// association the velocities are the simulator's bit for bit; a person seen for the first time,
// or after a gap longer than filter.max_gap observations, stands still (zero). The simulator knows
// who is who; the robot does not, so detections are associated here with the tracks of earlier
// observations: greedy nearest neighbour over all pairs (track, current detection) no farther
// apart than gate, shortest first (ties by index), each track and detection used once; a track
// last updated k > 1 observations ago is at its position moved on by its velocity for k - 1 of
// them (where it would have been one observation ago). With the default filter (alpha 1,
// max_gap 1) a track is the previous observation's detection, as in the paper's obs-orca. No ROS,
// unit-tested.
//
// The association is right whenever every person's own step is shorter than the distance from
// their previous position to anyone else's current one and within the gate: the usual case, as
// people's bodies keep their centres >= 0.6 m apart while a person walks 0.375 m per 0.25 s at
// 1.5 m/s. It fails when people pass close and fast, or when one leaves the view as another
// enters it within the gate (the simulator would give the newcomer zero).
#pragma once

#include <vector>

#include "pas/geometry.h"
#include "pas/tracker.h"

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
  // The simulator's filter and gap (config env.tracker; driver parameters tracker_alpha,
  // tracker_max_gap): a track unmatched for more than max_gap observations is dropped.
  pas::TrackerParams filter;
  void validate() const;  // throws std::invalid_argument naming the parameter
};

class PersonTracker {
 public:
  explicit PersonTracker(const TrackerParams& p);

  // Forgets everyone: the next update sees only first sightings (a new episode, as the
  // simulator's first observation of an episode).
  void reset();

  // The detections of one observation (centres [m], map frame), made from the scan of `stamp`
  // [s]; returns their velocities [m/s] in the same order. Observations are counted on the scan
  // clock: one (0, 1.5 time_step] after the one before is the next, a later one k steps on (k
  // its spacing in time steps, rounded); time going back (or standing still) drops every track.
  const std::vector<pas::Vec2>& update(const std::vector<pas::Vec2>& centres, double stamp);

  // The tracks after the last update: first those of its detections, in their order, then the
  // unmatched older tracks that a later detection may still continue (none with max_gap 1).
  const std::vector<pas::PersonTrack>& tracks() const { return tracks_; }
  // Per detection of the last update: the index of the track it continued among the previous
  // update's tracks() (with max_gap 1: among its detections), -1 for none.
  const std::vector<int>& matches() const { return match_; }
  // The velocities the last update returned.
  const std::vector<pas::Vec2>& velocities() const { return vel_; }

 private:
  struct Pair {
    double dist;
    int prev, cur;
  };
  TrackerParams p_;
  std::vector<pas::PersonTrack> tracks_, next_;
  int step_ = -1;  // the observation count of the last update; -1: none since reset
  double prev_stamp_ = 0.0;
  std::vector<pas::Vec2> vel_;
  std::vector<int> match_;
  std::vector<Pair> pairs_;
  std::vector<char> prev_used_;
};

}  // namespace pas_ros
