// The simulated person detector and its faults (docs/evaluation.md, "Detector faults").
//
// Every human the laser sees is a candidate. Per scan the detector then, in this order:
//   1. misses each candidate independently with probability miss_prob;
//   2. adds N(0, position_noise^2) to both coordinates of every kept detection (the disk keeps
//      the human's true radius);
//   3. adds Poisson(false_positives) phantom persons of radius phantom_radius, centres uniform by
//      area in the laser's angular field of view between phantom_range_min and
//      phantom_range_max of the robot (occlusion ignored);
//   4. delays the list by latency_steps scans: the list used at step t is the one computed at
//      step t - k, in the world frame of its own time; the first k steps of an episode get none.
// All draws come from the detector's own stream of the episode seed (Rng::jump of the seed's
// generator), in a fixed order, so the scenario's stream and therefore the crowd, the robot,
// G_t and the rewards never depend on these parameters, and with every fault at zero the
// detections are exactly the visible humans at their true positions.
//
// Per-episode ranges: each fault X has a companion X_max; -1 (the default) keeps X fixed, a value
// >= X makes every episode draw its own level uniformly from [X, X_max] (latency: an integer in
// X..X_max) from the scenario randomisation's stream (CrowdEnv::reset, Detector::set_levels).
#pragma once

#include <cstdint>
#include <vector>

#include "pas/common.h"
#include "pas/geometry.h"
#include "pas/laser.h"
#include "pas/rng.h"

namespace pas {

inline constexpr int kMaxDetectorLatency = 20;         // scans (5 s at 4 Hz)
inline constexpr double kMaxFalsePositives = 20.0;     // mean phantoms per scan

struct DetectorParams {
  double miss_prob = 0.0;        // probability a visible human is not detected, in [0, 1]
  double false_positives = 0.0;  // mean phantom detections per scan, in [0, 20]
  double position_noise = 0.0;   // sd of the detected position per axis [m], >= 0
  int latency_steps = 0;         // scans between a detection and its use, in [0, 20]
  // Upper ends of per-episode ranges [X, X_max]; -1: X is fixed.
  double miss_prob_max = -1.0;
  double false_positives_max = -1.0;
  double position_noise_max = -1.0;
  int latency_steps_max = -1;
  void validate() const;         // throws std::invalid_argument naming the parameter
  bool faultless() const {
    return miss_prob == 0.0 && false_positives == 0.0 && position_noise == 0.0 &&
           latency_steps == 0 && miss_prob_max <= 0.0 && false_positives_max <= 0.0 &&
           position_noise_max <= 0.0 && latency_steps_max <= 0;
  }
  bool ranged() const {
    return miss_prob_max >= 0.0 || false_positives_max >= 0.0 || position_noise_max >= 0.0 ||
           latency_steps_max >= 0;
  }
  // The largest latency any episode can have (sizes the pipeline).
  int max_latency() const { return latency_steps_max > latency_steps ? latency_steps_max : latency_steps; }
  // The levels of one episode from four uniforms in [0, 1): X + u * (X_max - X) where ranged.
  DetectorParams drawn(const double u[4]) const;

  // The parameter table (see ScenarioParams::for_each_field).
  template <typename Self, typename F>
  static void for_each_field(Self& self, F&& f) {
    f("miss_prob", self.miss_prob, ParamRule::in(0.0, 1.0));
    f("false_positives", self.false_positives, ParamRule::in(0.0, kMaxFalsePositives));
    f("position_noise", self.position_noise, ParamRule::at_least(0.0));
    f("latency_steps", self.latency_steps, ParamRule::in(0, kMaxDetectorLatency));
    f("miss_prob_max", self.miss_prob_max, ParamRule::in(-1.0, 1.0));  // -1 or >= miss_prob
    f("false_positives_max", self.false_positives_max, ParamRule::in(-1.0, kMaxFalsePositives));
    f("position_noise_max", self.position_noise_max, ParamRule::at_least(-1.0));
    f("latency_steps_max", self.latency_steps_max, ParamRule::in(-1, kMaxDetectorLatency));
  }
};

// One detected person: a disk in the world frame and the human it stems from.
struct Detection {
  Circle disk;  // centre [m], radius [m]
  int id = -1;  // index of the human, -1 for a phantom
};

class Detector {
 public:
  // phantom_radius [m]: the disk of a phantom; phantom_range_min / max [m]: the annulus around
  // the robot that holds phantom centres (none when max <= min).
  Detector(const DetectorParams& params, const LaserParams& laser, double phantom_radius,
           double phantom_range_min, double phantom_range_max);

  const DetectorParams& params() const { return params_; }

  // Starts the episode of `seed`: an empty pipeline and the detector stream of that seed.
  void reset(std::uint64_t seed);

  // The fault levels of the episode from now on (fixed values, no ranges; latency at most the
  // constructor's max_latency()). Call after reset.
  void set_levels(const DetectorParams& levels);

  // One scan at step `step` (0 at the episode start, then one more per call): `visible` flags
  // the humans the laser sees. Returns the detections to use now, humans in index order, then
  // phantoms.
  const std::vector<Detection>& update(int step, const Vec2& robot_position, double heading,
                                       const Circle* humans, const std::uint8_t* visible,
                                       int num_humans);

  // The list the last update returned.
  const std::vector<Detection>& current() const;

 private:
  DetectorParams params_;  // the levels in use (set_levels)
  double angle_min_, fov_;
  double phantom_radius_, phantom_range_min_, phantom_range_max_;
  Rng rng_;
  // Lists of the last latency_steps + 1 scans; head_ is the slot of the newest one.
  std::vector<std::vector<Detection>> ring_;
  int head_ = 0;
  int current_slot_ = -1;  // slot of the list in use; -1: none yet
};

}  // namespace pas
