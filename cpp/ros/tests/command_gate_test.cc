// CommandGate: the safety promises of RELIABILITY.md (driver row), on a hand-driven clock.
#include "pas_ros/command_gate.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

using pas_ros::Command;
using pas_ros::CommandGate;
using pas_ros::GateParams;
using pas_ros::Verdict;

namespace {

GateParams uni() {
  GateParams p;
  p.unicycle = true;
  p.max_linear_speed = 0.5;
  p.max_angular_speed = 1.0;
  p.max_linear_accel = 100.0;  // most tests look past the ramp
  p.max_angular_accel = 100.0;
  return p;
}

Command cmd(std::int64_t seq, std::int64_t obs, double v, double w) {
  Command c;
  c.seq = seq;
  c.obs_seq = obs;
  c.obs_utime = obs * 1000;
  c.unicycle = true;
  c.vel = {v, 0.0, w};
  return c;
}

}  // namespace

TEST(SafeClamp, NanBecomesZeroInfSaturates) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(pas_ros::safe_clamp(nan, -1, 1), 0.0);
  EXPECT_EQ(pas_ros::safe_clamp(INFINITY, -1, 1), 1.0);
  EXPECT_EQ(pas_ros::safe_clamp(-INFINITY, -1, 1), -1.0);
  EXPECT_EQ(pas_ros::safe_clamp(0.3, -1, 1), 0.3);
}

TEST(CommandGate, NothingBeforeACommandAfterStart) {
  CommandGate g(uni());
  for (double t = 0; t < 2; t += 0.05) EXPECT_FALSE(g.output(t, true).has_value());
}

TEST(CommandGate, ZeroWithinTimeoutThenZerosForHoldThenSilence) {
  CommandGate g(uni());
  g.note_observation(1, 1000, 0.0);
  ASSERT_EQ(g.offer(cmd(1, 1, 0.4, 0.2), 0.01), Verdict::kAccepted);
  auto o = g.output(0.02, true);
  ASSERT_TRUE(o);
  EXPECT_DOUBLE_EQ(o->vx, 0.4);
  EXPECT_DOUBLE_EQ(o->wz, 0.2);
  // Last command at 0.01 s: by 0.01 + command_timeout + one 50 ms tick the output is zero.
  // After the hold the output goes silent and stays silent (watched until 2.5 s).
  double first_zero = -1;
  int zeros = 0;
  bool silent = false;
  for (double t = 0.05; t < 2.5; t += 0.05) {
    auto out = g.output(t, true);
    if (silent) {
      EXPECT_FALSE(out) << "output again at t = " << t << " s after the silence";
      continue;
    }
    if (!out) {
      silent = true;
      EXPECT_GT(first_zero, 0);
      EXPECT_GT(t - first_zero, 0.99);
      continue;
    }
    if (out->vx == 0 && out->wz == 0) {
      if (first_zero < 0) first_zero = t;
      ++zeros;
    } else {
      EXPECT_LE(t - 0.01, g.params().command_timeout + 1e-9);
    }
  }
  EXPECT_TRUE(silent) << "the zeros never stopped";
  EXPECT_LE(first_zero - 0.01, 0.25);
  EXPECT_GE(zeros, 20);  // >= 10 Hz for 1 s at a 20 Hz tick
}

TEST(CommandGate, RejectsNonFiniteWrongKinematicsFrozenSeqUnknownAndOld) {
  CommandGate g(uni());
  g.note_observation(1, 1000, 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(g.offer(cmd(1, 1, nan, 0), 0.0), Verdict::kNonFinite);
  EXPECT_EQ(g.offer(cmd(1, 1, 0.1, INFINITY), 0.0), Verdict::kNonFinite);
  Command h = cmd(1, 1, 0.1, 0);
  h.unicycle = false;
  EXPECT_EQ(g.offer(h, 0.0), Verdict::kWrongKinematics);
  EXPECT_EQ(g.offer(cmd(2, 1, 0.1, 0), 0.0), Verdict::kAccepted);
  EXPECT_EQ(g.offer(cmd(2, 1, 0.1, 0), 0.05), Verdict::kStaleSeq);   // frozen seq
  EXPECT_EQ(g.offer(cmd(1, 1, 0.1, 0), 0.05), Verdict::kStaleSeq);   // replayed
  EXPECT_EQ(g.offer(cmd(3, 7, 0.1, 0), 0.05), Verdict::kUnknownObservation);
  Command wrong_utime = cmd(4, 1, 0.1, 0);
  wrong_utime.obs_utime = 5;  // same seq from before a driver restart
  EXPECT_EQ(g.offer(wrong_utime, 0.05), Verdict::kUnknownObservation);
  EXPECT_EQ(g.offer(cmd(5, 1, 0.1, 0), 0.59), Verdict::kAccepted);
  EXPECT_EQ(g.offer(cmd(6, 1, 0.1, 0), 0.7), Verdict::kTooOld);  // observation 0.7 s old
  EXPECT_EQ(g.accepted(), 2u);
  EXPECT_EQ(g.refused()[static_cast<int>(Verdict::kNonFinite)], 2u);
}

TEST(CommandGate, RestartedInferenceAcceptedOnANewerObservation) {
  CommandGate g(uni());
  g.note_observation(1, 1000, 0.0);
  ASSERT_EQ(g.offer(cmd(500, 1, 0.1, 0), 0.0), Verdict::kAccepted);
  EXPECT_EQ(g.offer(cmd(1, 1, 0.1, 0), 0.01), Verdict::kStaleSeq);  // same observation
  g.note_observation(2, 2000, 0.25);
  EXPECT_EQ(g.offer(cmd(2, 2, 0.1, 0), 0.26), Verdict::kAccepted);   // seq 2 < 500, newer answer
}

TEST(CommandGate, FrozenSeqStopsTheRobot) {
  CommandGate g(uni());
  g.note_observation(1, 1000, 0.0);
  ASSERT_EQ(g.offer(cmd(1, 1, 0.3, 0), 0.0), Verdict::kAccepted);
  double t = 0.0;
  bool stopped = false;
  for (; t < 0.5; t += 0.05) {
    g.offer(cmd(1, 1, 0.3, 0), t);  // the same message again and again
    auto o = g.output(t, true);
    if (o && o->vx == 0.0) {
      stopped = true;
      break;
    }
  }
  EXPECT_TRUE(stopped);
  EXPECT_LE(t, 0.25);
}

TEST(CommandGate, ClampsSpeedsNeverOverLimit) {
  CommandGate g(uni());
  g.note_observation(1, 1000, 0.0);
  ASSERT_EQ(g.offer(cmd(1, 1, 7.0, -30.0), 0.0), Verdict::kAccepted);
  auto o = g.output(0.0, true);
  ASSERT_TRUE(o);
  EXPECT_DOUBLE_EQ(o->vx, 0.5);
  EXPECT_DOUBLE_EQ(o->wz, -1.0);
  EXPECT_EQ(o->vy, 0.0);
}

TEST(CommandGate, HolonomicSpeedClampKeepsDirection) {
  GateParams p = uni();
  p.unicycle = false;
  p.max_linear_speed = 2.0;
  CommandGate g(p);
  g.note_observation(1, 1000, 0.0);
  Command c = cmd(1, 1, 3.0, 0.0);
  c.unicycle = false;
  c.vel = {3.0, 4.0, 0.0};
  ASSERT_EQ(g.offer(c, 0.0), Verdict::kAccepted);
  auto o = g.output(0.0, true);
  ASSERT_TRUE(o);
  EXPECT_NEAR(o->vx, 1.2, 1e-12);
  EXPECT_NEAR(o->vy, 1.6, 1e-12);
}

TEST(CommandGate, AccelerationLimitedBrakingNot) {
  GateParams p = uni();
  p.max_linear_accel = 1.0;
  CommandGate g(p);
  double t = 0.0;
  std::int64_t seq = 0;
  double v = 0.0;
  for (int k = 0; k < 10; ++k, t += 0.05) {
    g.note_observation(k + 1, (k + 1) * 1000, t);
    ASSERT_EQ(g.offer(cmd(++seq, k + 1, 0.5, 0), t), Verdict::kAccepted);
    auto o = g.output(t, true);
    ASSERT_TRUE(o);
    EXPECT_LE(o->vx - v, 1.0 * 0.05 + 1e-12);
    v = o->vx;
  }
  EXPECT_NEAR(v, 0.5, 1e-9);
  g.note_observation(100, 100000, t);
  ASSERT_EQ(g.offer(cmd(++seq, 100, 0.0, 0), t), Verdict::kAccepted);
  EXPECT_EQ(g.output(t, true)->vx, 0.0);  // braking at once
}

TEST(CommandGate, StaleInputsStopAndOldCommandNeverResumes) {
  CommandGate g(uni());
  g.note_observation(1, 1000, 0.0);
  ASSERT_EQ(g.offer(cmd(1, 1, 0.3, 0), 0.0), Verdict::kAccepted);
  EXPECT_EQ(g.output(0.01, true)->vx, 0.3);
  EXPECT_EQ(g.output(0.05, false)->vx, 0.0);  // scan, odometry or TF went stale
  EXPECT_EQ(g.output(0.06, true)->vx, 0.0);   // inputs back, but no new command: still zero
}

TEST(CommandGate, StopForgetsTheCommand) {
  CommandGate g(uni());
  g.note_observation(1, 1000, 0.0);
  ASSERT_EQ(g.offer(cmd(1, 1, 0.3, 0), 0.0), Verdict::kAccepted);
  EXPECT_EQ(g.output(0.0, true)->vx, 0.3);
  g.stop(0.01);
  EXPECT_EQ(g.output(0.02, true)->vx, 0.0);
}

TEST(GateParams, ValidateNamesTheParameter) {
  GateParams p;
  p.max_linear_speed = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = GateParams();
  p.command_timeout = 0.3;
  try {
    p.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("command_timeout"), std::string::npos);
  }
}
