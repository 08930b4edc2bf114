#include "pas/tracker.h"

namespace pas {

void TrackerParams::validate() const {
  validate_fields(*this, "tracker.");
}

Vec2 track_update(PersonTrack& track, const Vec2& z, int step, double time_step,
                  const TrackerParams& p) {
  if (!continues(track, step, p)) {
    track = {z, Vec2::Zero(), step, false};
    return track.velocity;
  }
  const double dt = (step - track.step) * time_step;
  if (!track.moving || p.alpha == 1.0) {
    track.velocity = (z - track.position) / dt;
    track.position = z;
  } else {
    const Vec2 predicted = track.position + track.velocity * dt;
    const Vec2 r = z - predicted;
    track.position = predicted + p.alpha * r;
    track.velocity += (p.beta() / dt) * r;
  }
  track.step = step;
  track.moving = true;
  return track.velocity;
}

}  // namespace pas
