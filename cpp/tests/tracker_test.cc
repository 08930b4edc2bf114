// The model-based robot's person tracker (tracker.h): the default is the finite difference of
// before, the filter cuts detection noise, gaps within max_gap keep the track, and CrowdEnv's
// observed velocities are the tracker's.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "pas/crowd.h"
#include "pas/rng.h"
#include "pas/tracker.h"

using namespace pas;

namespace {

constexpr double kDt = 0.25;

TEST(Tracker, DefaultsAreTheFiniteDifference) {
  const TrackerParams p;
  PersonTrack tr;
  EXPECT_EQ(track_update(tr, Vec2(1.0, 2.0), 0, kDt, p), Vec2(0, 0));  // first sighting
  const Vec2 zs[] = {{1.3, 1.9}, {1.45, 2.2}, {1.2, 2.3}};
  Vec2 last(1.0, 2.0);
  for (int k = 0; k < 3; ++k) {
    const Vec2 v = track_update(tr, zs[k], k + 1, kDt, p);
    EXPECT_EQ(v, Vec2((zs[k] - last) / kDt)) << k;  // bit for bit
    last = zs[k];
  }
  // A gap of one step (max_gap 1) starts again, standing still.
  EXPECT_EQ(track_update(tr, Vec2(0.0, 0.0), 5, kDt, p), Vec2(0, 0));
  EXPECT_EQ(track_update(tr, Vec2(0.5, 0.0), 6, kDt, p), Vec2(2.0, 0.0));
}

TEST(Tracker, BenedictBordnerGains) {
  TrackerParams p;
  EXPECT_DOUBLE_EQ(p.beta(), 1.0);
  p.alpha = 0.5;
  EXPECT_DOUBLE_EQ(p.beta(), 0.25 / 1.5);
}

// A person walking at constant velocity, detected with Gaussian noise: the filter's velocity
// error is a fraction of the finite difference's, and without noise it converges to the truth.
TEST(Tracker, FilterCutsNoiseAndFollowsAConstantVelocity) {
  const Vec2 v_true(0.8, -0.6);
  auto rms_error = [&](double alpha, double noise) {
    TrackerParams p;
    p.alpha = alpha;
    Rng rng(7);
    PersonTrack tr;
    double sum = 0.0;
    int n = 0;
    for (int k = 0; k < 400; ++k) {
      const Vec2 z = Vec2(-3.0, 2.0) + v_true * (k * kDt) +
                     noise * Vec2(rng.normal(), rng.normal());
      const Vec2 v = track_update(tr, z, k, kDt, p);
      if (k >= 20) sum += (v - v_true).squaredNorm(), ++n;
    }
    return std::sqrt(sum / n);
  };
  EXPECT_LT(rms_error(0.5, 0.0), 1e-9);
  const double raw = rms_error(1.0, 0.05), filtered = rms_error(0.5, 0.05);
  EXPECT_NEAR(raw, 0.05 * std::sqrt(2.0) / kDt * std::sqrt(2.0), 0.06);  // both axes
  EXPECT_LT(filtered, 0.5 * raw);
}

TEST(Tracker, GapsWithinMaxGapKeepTheTrack) {
  TrackerParams p;
  p.max_gap = 3;
  PersonTrack tr;
  track_update(tr, Vec2(0, 0), 0, kDt, p);
  // Seen again three steps later: the displacement over the three steps.
  EXPECT_EQ(track_update(tr, Vec2(0.75, 0), 3, kDt, p), Vec2(1.0, 0.0));
  EXPECT_TRUE(continues(tr, 6, p));
  EXPECT_FALSE(continues(tr, 7, p));
  EXPECT_FALSE(continues(tr, 3, p));  // the same step again
  EXPECT_EQ(track_update(tr, Vec2(9, 9), 7, kDt, p), Vec2(0, 0));  // too late: a new track
}

TEST(Tracker, BadParametersAreRefusedByName) {
  for (double alpha : {0.0, -0.1, 1.5, std::nan("")}) {
    TrackerParams p;
    p.alpha = alpha;
    try {
      p.validate();
      ADD_FAILURE() << alpha;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("tracker.alpha"), std::string::npos) << e.what();
    }
  }
  for (int gap : {0, 21}) {
    TrackerParams p;
    p.max_gap = gap;
    EXPECT_THROW(p.validate(), std::invalid_argument);
  }
}

// CrowdEnv's observed velocities are the tracker's, run on its detections with the identities.
TEST(Tracker, CrowdEnvGivesObsOrcaTheTrackersVelocities) {
  EnvParams params;
  params.detector.position_noise = 0.05;
  params.detector.miss_prob = 0.2;
  params.tracker.alpha = 0.5;
  params.tracker.max_gap = 4;
  CrowdEnv env(params);
  env.reset(11);
  std::vector<PersonTrack> mine(env.num_humans());
  int checked = 0;
  for (int t = 0; t < 40 && env.step_count() == t; ++t) {
    for (const Detection& d : env.detections()) {
      if (d.id < 0) continue;
      const Vec2 v = track_update(mine[d.id], d.disk.center, t, params.scenario.time_step,
                                  params.tracker);
      EXPECT_EQ(env.observed_velocities()[d.id], v) << "step " << t << " human " << d.id;
      ++checked;
    }
    env.step(0.3, 0.2);
  }
  EXPECT_GT(checked, 40);
}

}  // namespace
