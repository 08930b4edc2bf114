// The model-based robot's person tracker: the velocity of each detected person that obs-orca (and
// the prior of model.prior) avoids, from the person's detections over time.
//
// One track per person: a position, a velocity and the step of its newest detection. A detection
// at step t of a track last updated at step s, with gap = t - s in [1, max_gap]:
//   - the track's first successor (it has had no velocity yet): velocity = (z - position) / dt,
//     position = z, with dt = gap * time_step;
//   - later ones, an alpha-beta filter (constant velocity): predicted = position + velocity * dt,
//     r = z - predicted, position = predicted + alpha r, velocity += beta r / dt, with beta =
//     alpha^2 / (2 - alpha) (Benedict and Bordner's gains: the least squares trade between noise
//     and lag for a constant-velocity target). alpha = 1 gives beta = 1, the finite difference
//     again, computed as one.
// A detection with no track, or after a gap longer than max_gap, starts one: position z, velocity
// zero (a person seen for the first time stands still).
// Defaults (alpha 1, max_gap 1): velocity = displacement since the step before, zero after any
// gap: the tracker of the paper's obs-orca and of every result before env.tracker existed.
//
// The simulator knows who is who (CrowdEnv::observe keeps one track per human); the ROS driver
// associates its detections with its tracks first (pas_ros::PersonTracker) and then calls the
// same update, so both give obs-orca the same velocities from the same detections.
#pragma once

#include "pas/common.h"
#include "pas/geometry.h"

namespace pas {

struct TrackerParams {
  double alpha = 1.0;  // the filter's position gain, in (0, 1]; 1: finite differences
  int max_gap = 1;     // the longest gap [steps] a track survives, in [1, 20]
  void validate() const;  // throws std::invalid_argument naming the parameter
  double beta() const { return alpha * alpha / (2.0 - alpha); }

  // The parameter table (see ScenarioParams::for_each_field).
  template <typename Self, typename F>
  static void for_each_field(Self& self, F&& f) {
    f("alpha", self.alpha, ParamRule::above_up_to(0.0, 1.0));
    f("max_gap", self.max_gap, ParamRule::in(1, 20));
  }
};

struct PersonTrack {
  Vec2 position{0, 0};  // [m]
  Vec2 velocity{0, 0};  // [m/s]
  int step = -1;        // the step of the newest detection; -1: no track
  bool moving = false;  // whether the velocity has been estimated (a successor was seen)
};

// Whether a detection at `step` continues `track` (a track exists and the gap is within max_gap).
inline bool continues(const PersonTrack& track, int step, const TrackerParams& p) {
  return track.step >= 0 && step > track.step && step - track.step <= p.max_gap;
}

// Updates `track` with a detection at centre z [m] at `step`; time_step [s] is the spacing of
// steps. Returns the new velocity.
Vec2 track_update(PersonTrack& track, const Vec2& z, int step, double time_step,
                  const TrackerParams& p);

}  // namespace pas
