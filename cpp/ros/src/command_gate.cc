#include "pas_ros/command_gate.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace pas_ros {

double safe_clamp(double x, double lo, double hi) {
  if (std::isnan(x)) return 0.0;
  return x < lo ? lo : (x > hi ? hi : x);
}

namespace {
void require(bool ok, const char* name, const char* rule, double v) {
  if (!ok)
    throw std::invalid_argument(std::string(name) + " must be " + rule + ", got " +
                                std::to_string(v));
}
bool finite_pos(double x) { return std::isfinite(x) && x > 0; }

// One axis: move from `from` towards `to` by at most `max_step`, except that reducing the
// magnitude towards zero (braking, same sign) is never limited.
double towards(double from, double to, double max_step) {
  const bool braking = (from >= 0 && to >= 0 && to <= from) || (from <= 0 && to <= 0 && to >= from);
  if (braking) return to;
  return from + safe_clamp(to - from, -max_step, max_step);
}
}  // namespace

void GateParams::validate() const {
  require(finite_pos(max_linear_speed), "max_linear_speed", "> 0", max_linear_speed);
  require(finite_pos(max_angular_speed), "max_angular_speed", "> 0", max_angular_speed);
  require(finite_pos(max_linear_accel), "max_linear_accel", "> 0", max_linear_accel);
  require(finite_pos(max_angular_accel), "max_angular_accel", "> 0", max_angular_accel);
  require(finite_pos(command_timeout) && command_timeout <= 0.25, "command_timeout",
          "in (0, 0.25] s", command_timeout);
  require(std::isfinite(zero_hold) && zero_hold >= 0, "zero_hold", ">= 0", zero_hold);
  require(finite_pos(max_observation_age), "max_observation_age", "> 0", max_observation_age);
}

const char* verdict_name(Verdict v) {
  switch (v) {
    case Verdict::kAccepted: return "accepted";
    case Verdict::kNonFinite: return "non_finite";
    case Verdict::kWrongKinematics: return "wrong_kinematics";
    case Verdict::kStaleSeq: return "stale_seq";
    case Verdict::kUnknownObservation: return "unknown_observation";
    case Verdict::kTooOld: return "too_old";
    default: return "?";
  }
}

CommandGate::CommandGate(const GateParams& p) : p_(p) { p_.validate(); }

void CommandGate::note_observation(std::int64_t seq, std::int64_t utime, double now) {
  sent_.push_back({seq, utime, now});
  while (!sent_.empty() && (sent_.size() > 64 || now - sent_.front().time > p_.max_observation_age))
    sent_.pop_front();
}

Verdict CommandGate::offer(const Command& c, double now) {
  Verdict v = Verdict::kAccepted;
  const Sent* match = nullptr;
  for (const Sent& s : sent_)
    if (s.seq == c.obs_seq && s.utime == c.obs_utime) match = &s;
  if (!std::isfinite(c.vel.vx) || !std::isfinite(c.vel.vy) || !std::isfinite(c.vel.wz))
    v = Verdict::kNonFinite;
  else if (c.unicycle != p_.unicycle || (c.unicycle && c.vel.vy != 0.0))
    v = Verdict::kWrongKinematics;
  else if (c.seq <= last_seq_ && c.obs_seq <= last_obs_seq_)
    v = Verdict::kStaleSeq;  // a restarted inference process (seq from 1) answering a newer
                             // observation is a new stream and is accepted
  else if (match == nullptr)
    v = Verdict::kUnknownObservation;
  else if (now - match->time > p_.max_observation_age)
    v = Verdict::kTooOld;
  if (v != Verdict::kAccepted) {
    ++refused_[static_cast<int>(v)];
    return v;
  }
  last_seq_ = c.seq;
  last_obs_seq_ = c.obs_seq;
  cmd_ = c;
  cmd_.vel = clamp_speed(c.vel);
  cmd_time_ = now;
  has_cmd_ = true;
  ++accepted_;
  return v;
}

Velocity CommandGate::clamp_speed(Velocity v) const {
  if (p_.unicycle) {
    v.vx = safe_clamp(v.vx, -p_.max_linear_speed, p_.max_linear_speed);
    v.vy = 0.0;
  } else {
    const double s = std::hypot(v.vx, v.vy);
    if (!(s <= p_.max_linear_speed)) {
      const double k = std::isfinite(s) && s > 0 ? p_.max_linear_speed / s : 0.0;
      v.vx = safe_clamp(v.vx * k, -p_.max_linear_speed, p_.max_linear_speed);
      v.vy = safe_clamp(v.vy * k, -p_.max_linear_speed, p_.max_linear_speed);
    }
  }
  v.wz = safe_clamp(v.wz, -p_.max_angular_speed, p_.max_angular_speed);
  return v;
}

Velocity CommandGate::limit_accel(const Velocity& target, double dt) const {
  const Velocity from = have_last_out_ ? last_out_ : Velocity{};
  const double lin = p_.max_linear_accel * dt, ang = p_.max_angular_accel * dt;
  Velocity out;
  out.vx = towards(from.vx, target.vx, lin);
  out.vy = towards(from.vy, target.vy, lin);
  out.wz = towards(from.wz, target.wz, ang);
  return clamp_speed(out);
}

void CommandGate::stop(double now) {
  has_cmd_ = false;
  if (active_) {
    active_ = false;
    zeroing_ = true;
    zero_since_ = now;
  }
}

std::optional<Velocity> CommandGate::output(double now, bool inputs_ok) {
  const bool fresh = has_cmd_ && inputs_ok && now - cmd_time_ >= 0 &&
                     now - cmd_time_ <= p_.command_timeout;
  if (fresh) {
    // dt since the last output, capped: after silence the ramp starts from zero.
    const double dt = have_last_out_ ? safe_clamp(now - last_out_time_, 0.0, 0.1) : 0.05;
    Velocity v = limit_accel(cmd_.vel, dt);
    active_ = true;
    zeroing_ = false;
    last_out_ = v;
    last_out_time_ = now;
    have_last_out_ = true;
    return v;
  }
  if (active_) {  // the command went stale or an input did: stop now
    active_ = false;
    zeroing_ = true;
    zero_since_ = now;
    has_cmd_ = has_cmd_ && inputs_ok;  // a stale command is never resumed after an input fault
  }
  if (zeroing_) {
    if (now - zero_since_ <= p_.zero_hold) {
      last_out_ = Velocity{};
      last_out_time_ = now;
      have_last_out_ = true;
      return Velocity{};
    }
    zeroing_ = false;
  }
  have_last_out_ = false;
  return std::nullopt;
}

}  // namespace pas_ros
