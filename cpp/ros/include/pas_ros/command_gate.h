// The driver's safety gate: which velocity reaches the base, if any (no ROS, unit-tested).
//
// Every command offered is checked (finite, right kinematics, newer seq than the last accepted,
// answering one of this driver's own recent observations); accepted commands are clamped to the
// speed limits. output() is called at the publish rate and whenever a new answer arrives:
//
//   - while the last accepted command is fresher than command_timeout and the inputs are fresh:
//     the command, with acceleration limits towards it (braking towards zero is never limited);
//   - otherwise zero at once, then zero on every call for zero_hold seconds, then nothing
//     (silence lets a velocity mux fall back to other sources; the Kobuki base stops by itself
//     0.6 s after the last message).
//
// A new gate (driver restart) outputs nothing until a valid command for one of its own
// observations arrives. Times are seconds on a steady clock, supplied by the caller.
// Velocities are in base_link: vx forward [m/s], vy left [m/s], wz yaw rate [rad/s].
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <optional>

namespace pas_ros {

// NaN-safe clamp: NaN maps to 0 (std::clamp and x > 0 ? min : max pass NaN through).
double safe_clamp(double x, double lo, double hi);

struct GateParams {
  bool unicycle = true;              // unicycle: vy is always 0
  double max_linear_speed = 0.5;     // |v| or |(vx, vy)| [m/s], > 0
  double max_angular_speed = 1.0;    // |wz| [rad/s], > 0
  double max_linear_accel = 0.8;     // [m/s^2], > 0; applies when speeding up
  double max_angular_accel = 8.0;    // [rad/s^2], > 0; applies when turning faster
  double command_timeout = 0.15;     // a command is fresh this long after receipt [s], > 0
  double zero_hold = 1.0;            // zeros are published this long after a stop [s], >= 0
  double max_observation_age = 0.6;  // a command must answer an observation sent this recently [s]
  void validate() const;             // throws std::invalid_argument naming the parameter
};

struct Velocity {
  double vx = 0.0, vy = 0.0, wz = 0.0;
};

// A decoded command, already rotated into base_link.
struct Command {
  std::int64_t seq = 0;        // the inference process's command seq
  std::int64_t obs_seq = 0;    // the observation it answers
  std::int64_t obs_utime = 0;  // that observation's utime [us]
  bool unicycle = true;
  Velocity vel;
};

enum class Verdict : int {
  kAccepted = 0,
  kNonFinite,
  kWrongKinematics,
  kStaleSeq,            // neither seq nor obs_seq newer than the last accepted (frozen, replayed)
  kUnknownObservation,  // answers no observation this driver sent (e.g. before a restart)
  kTooOld,              // answers an observation older than max_observation_age
  kCount
};
const char* verdict_name(Verdict v);

class CommandGate {
 public:
  explicit CommandGate(const GateParams& p);

  const GateParams& params() const { return p_; }

  // The driver sent observation (seq, utime) at `now`.
  void note_observation(std::int64_t seq, std::int64_t utime, double now);

  // Checks and stores a command received at `now`. Returns why it was refused, if it was.
  Verdict offer(const Command& c, double now);

  // What to publish at `now`: a velocity, or nothing. inputs_ok: sensors and pose fresh and a
  // goal active. Never returns a non-finite or over-limit velocity.
  std::optional<Velocity> output(double now, bool inputs_ok);

  // Forget the command and stop (e.g. goal reached or cancelled); zeros follow for zero_hold.
  void stop(double now);

  bool active() const { return active_; }
  std::uint64_t accepted() const { return accepted_; }
  const std::array<std::uint64_t, static_cast<int>(Verdict::kCount)>& refused() const {
    return refused_;
  }
  // The observation the command in force answers (0: none).
  std::int64_t current_obs_seq() const { return has_cmd_ ? cmd_.obs_seq : 0; }

 private:
  struct Sent {
    std::int64_t seq, utime;
    double time;
  };
  Velocity clamp_speed(Velocity v) const;
  Velocity limit_accel(const Velocity& target, double dt) const;

  GateParams p_;
  std::deque<Sent> sent_;
  bool has_cmd_ = false;
  Command cmd_;
  double cmd_time_ = 0.0;
  std::int64_t last_seq_ = 0, last_obs_seq_ = 0;
  bool active_ = false;        // publishing the command (not zeros, not silence)
  bool zeroing_ = false;       // publishing zeros since zero_since_
  double zero_since_ = 0.0;
  Velocity last_out_;
  double last_out_time_ = 0.0;
  bool have_last_out_ = false;
  std::uint64_t accepted_ = 0;
  std::array<std::uint64_t, static_cast<int>(Verdict::kCount)> refused_{};
};

}  // namespace pas_ros
