// The person tracker on constructed detection streams: velocities, first sightings, the gate,
// gaps and the nearest-first association.
#include "pas_ros/person_tracker.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <vector>

using pas::Vec2;
using pas_ros::PersonTracker;
using pas_ros::TrackerParams;

namespace {

constexpr double kDt = 0.25;

PersonTracker tracker(double gate = 0.75) { return PersonTracker(TrackerParams{gate, kDt}); }

}  // namespace

TEST(PersonTracker, FirstSightingStandsStillThenDisplacementOverTimeStep) {
  PersonTracker t = tracker();
  const std::vector<Vec2> a = {{1.0, 2.0}, {-3.0, 0.5}};
  const std::vector<Vec2> b = {{1.3, 2.1}, {-3.0, 0.25}};
  for (const Vec2& v : t.update(a, 10.0)) EXPECT_EQ(v, Vec2(0, 0));
  const auto& v = t.update(b, 10.25);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0], Vec2((b[0] - a[0]) / kDt));  // the simulator's expression, bit for bit
  EXPECT_EQ(v[1], Vec2((b[1] - a[1]) / kDt));
  EXPECT_EQ(t.matches(), (std::vector<int>{0, 1}));
}

TEST(PersonTracker, OrderOfTheDetectionsDoesNotMatter) {
  PersonTracker t = tracker();
  t.update({{0, 0}, {2, 0}, {0, 3}}, 0.0);
  const auto& v = t.update({{0.1, 3.0}, {0.2, 0.0}, {2.0, -0.1}}, kDt);
  EXPECT_EQ(t.matches(), (std::vector<int>{2, 0, 1}));
  EXPECT_NEAR(v[0].x(), 0.4, 1e-12);
  EXPECT_NEAR(v[1].x(), 0.8, 1e-12);
  EXPECT_NEAR(v[2].y(), -0.4, 1e-12);
}

TEST(PersonTracker, BeyondTheGateIsANewPerson) {
  PersonTracker t = tracker(0.5);
  t.update({{0, 0}}, 0.0);
  EXPECT_EQ(t.update({{0.5, 0.0}}, kDt)[0], Vec2(0.5 / kDt, 0.0));  // at the gate: matched
  EXPECT_EQ(t.update({{1.0 + 1e-9, 0.0}}, 2 * kDt)[0], Vec2(0, 0));  // beyond: new
  EXPECT_EQ(t.matches(), (std::vector<int>{-1}));
}

TEST(PersonTracker, AppearingAndLeavingPeople) {
  PersonTracker t = tracker();
  t.update({{0, 0}, {5, 5}}, 0.0);
  // the second left, a third appeared far from both
  const auto& v = t.update({{-4, 1}, {0.1, 0.0}}, kDt);
  EXPECT_EQ(t.matches(), (std::vector<int>{-1, 0}));
  EXPECT_EQ(v[0], Vec2(0, 0));
  EXPECT_NEAR(v[1].x(), 0.4, 1e-12);
  // nobody now, then the first one back: a first sighting again (not seen the step before)
  EXPECT_TRUE(t.update({}, 2 * kDt).empty());
  EXPECT_EQ(t.update({{0.2, 0.0}}, 3 * kDt)[0], Vec2(0, 0));
}

TEST(PersonTracker, ShortestPairsFirstAndEachDetectionOnce) {
  PersonTracker t = tracker(1.0);
  t.update({{0, 0}, {0.7, 0}}, 0.0);
  // Both now near the second's old place: the nearer detection takes it (0.05 m), the other
  // one gets the first person (0.8 m, within the gate).
  t.update({{0.65, 0}, {0.8, 0}}, kDt);
  EXPECT_EQ(t.matches(), (std::vector<int>{1, 0}));
  t.update({{0.65, 0}, {0.8, 0}}, 2 * kDt);
  EXPECT_EQ(t.matches(), (std::vector<int>{0, 1}));
  // Three now, two before: one of them is new.
  t.update({{0.66, 0}, {0.79, 0}, {0.72, 0}}, 3 * kDt);
  EXPECT_EQ(t.matches(), (std::vector<int>{0, 1, -1}));
}

TEST(PersonTracker, TiesAreBrokenByIndex) {
  PersonTracker t = tracker();
  t.update({{-0.2, 0}, {0.2, 0}}, 0.0);
  t.update({{0, 0}}, kDt);  // 0.2 m from both
  EXPECT_EQ(t.matches(), (std::vector<int>{0}));
}

TEST(PersonTracker, AGapOrTimeGoingBackOrAResetMatchesNobody) {
  PersonTracker t = tracker();
  t.update({{0, 0}}, 0.0);
  EXPECT_EQ(t.update({{0.1, 0}}, 1.5 * kDt + 1e-6)[0], Vec2(0, 0));  // an observation skipped
  EXPECT_NE(t.update({{0.2, 0}}, 2.5 * kDt)[0], Vec2(0, 0));        // 1 time step: matched
  EXPECT_EQ(t.update({{0.3, 0}}, 2.0 * kDt)[0], Vec2(0, 0));        // time went back
  EXPECT_EQ(t.update({{0.4, 0}}, 2.0 * kDt)[0], Vec2(0, 0));        // the same stamp
  EXPECT_NE(t.update({{0.5, 0}}, 3.0 * kDt)[0], Vec2(0, 0));
  t.reset();
  EXPECT_EQ(t.update({{0.6, 0}}, 4.0 * kDt)[0], Vec2(0, 0));
}

TEST(PersonTracker, ParametersAreChecked) {
  EXPECT_THROW(tracker(0.0), std::invalid_argument);
  EXPECT_THROW(tracker(-1.0), std::invalid_argument);
  EXPECT_THROW(PersonTracker(TrackerParams{0.5, 0.0}), std::invalid_argument);
  EXPECT_THROW(PersonTracker(TrackerParams{std::nan(""), kDt}), std::invalid_argument);
}

// The filtered tracker (env.tracker): a track continued over a missed observation, its velocity
// the simulator's update of the same detections, and a track dropped after max_gap.
TEST(PersonTracker, FilteredTracksBridgeMissedObservations) {
  TrackerParams p{0.75, kDt};
  p.filter.alpha = 0.5;
  p.filter.max_gap = 3;
  PersonTracker t(p);
  pas::PersonTrack sim;  // the simulator's track of the same person
  const Vec2 zs[] = {{0, 0}, {0.2, 0}, {0.45, 0.02}, {0.95, 0.01}, {1.2, -0.02}};
  const int steps[] = {0, 1, 2, 4, 5};  // step 3 missed
  for (int k = 0; k < 5; ++k) {
    const Vec2 v = t.update({zs[k], Vec2(3.0, 3.0)}, steps[k] * kDt)[0];
    EXPECT_EQ(v, pas::track_update(sim, zs[k], steps[k], kDt, p.filter)) << k;
  }
  EXPECT_EQ(t.matches()[0], 0);
  // The person at (3, 3) leaves; the track stays for two more observations, then is gone.
  t.update({Vec2(1.45, 0)}, 6 * kDt);
  EXPECT_EQ(t.tracks().size(), 2u);
  t.update({Vec2(1.7, 0)}, 8 * kDt);  // an observation skipped: step 8
  EXPECT_EQ(t.tracks().size(), 1u);
  EXPECT_EQ(t.matches(), (std::vector<int>{0}));
  // Returning within the gate of its last position times the gap, after 3 steps: continued.
  t.update({}, 9 * kDt);
  t.update({}, 10 * kDt);
  EXPECT_NE(t.update({Vec2(2.4, 0)}, 11 * kDt)[0], Vec2(0, 0));
  // After 4 it is a new person.
  for (int k = 12; k < 16; ++k) t.update({}, k * kDt);
  EXPECT_EQ(t.update({Vec2(3.0, 0)}, 16 * kDt)[0], Vec2(0, 0));
}

TEST(PersonTracker, FilterParametersAreCheckedWithTheDriversNames) {
  TrackerParams p{0.75, kDt};
  p.filter.alpha = 0.0;
  try {
    PersonTracker bad(p);
    FAIL() << "accepted alpha 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("parameter tracker_alpha"), std::string::npos)
        << e.what();
  }
  p.filter = pas::TrackerParams();
  p.filter.max_gap = 21;
  EXPECT_THROW(PersonTracker{p}, std::invalid_argument);
}
