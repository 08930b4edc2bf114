"""Actions inside the robot's limits: the squashed action distribution (``model.action_dist``).

With ``gaussian`` (upstream's design) the policy samples the env's action a ~ N(mean, std) and the
env clips it to the robot's limits, so a wide std makes almost every sample a bound and the PPO
ratio is computed on a sample the robot never executed. With ``squashed`` the policy samples
u ~ N(mean, std) in R^2 and applies a = g(u, s), a bijection from R^2 onto the open set of actions
the robot can execute from its state s, so that the stochastic policy of training and the mean
policy at test drive the same robot and the log-probability is that of the applied action:

    log p(a | s) = log N(u; mean, std) - log |det dg/du|

unicycle (a = (dv [m/s], dtheta [rad]) per step):
    a = (max_dv tanh u_0, max_dtheta tanh u_1)
    log |det J| = log max_dv + log max_dtheta + sum_i log(1 - tanh^2 u_i)
holonomic (a = desired velocity; the env moves the velocity by at most max_dv = accel * dt):
    a = v + max_dv tanh(r) u / r,   r = |u|,  v = (s_2, s_3) the robot's velocity
    log |det J| = 2 log max_dv + log(1 - tanh^2 r) + log(tanh(r) / r)
    (the radial map's Jacobian: tanh'(r) along u, tanh(r) / r across it)

The env then applies a without clipping, except the holonomic speed limit (robot_max_speed), which
the disk does not know. The PPO ratio p_new(a) / p_old(a) equals p_new(u) / p_old(u): the
Jacobian term is the same function of the stored u in both, and cancels.

``command`` (ours): the policy chooses the velocity command the robot is sent, as ``cmd_vel`` on
the Turtlebot, and the base's acceleration limit is part of the robot, not of the action:

unicycle: c = (max_speed tanh u_0, max_dtheta tanh u_1), a target speed and a turn;
    a = (clip(c_0 - v, +-max_dv), c_1), v = s_5 the robot's speed
    log |det J| = log max_speed + log max_dtheta + sum_i log(1 - tanh^2 u_i)   (of c)
holonomic: c = max_speed tanh(r) u / r, the velocity inside the speed disk;
    a = v + (c - v) min(1, max_dv / |c - v|), v = (s_2, s_3)
    log |det J| = 2 log max_speed + log(1 - tanh^2 r) + log(tanh(r) / r)       (of c)

The log-probability is that of the command c, a bijection of u; the step the env applies is a
function of c and the state (the same clip as the env's and the driver's), so the policy's
noise is not integrated by the robot: braking to a stop is one choice (c_0 = 0) held for as many
steps as the base needs, where ``squashed`` needs a run of negative samples.
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["LimitSquash", "squash_for"]

_EPS = 1e-6
_INSIDE = 1e-3  # a teacher's action at a limit is taken this far inside it (preimage)


class LimitSquash(nn.Module):
    """u (N, 2) and the robot state s (N, S) -> the env's action (N, 2) inside the limits."""

    def __init__(self, holonomic: bool, max_dv: float, max_dtheta: float = 0.0,
                 max_speed: float = 0.0):
        super().__init__()
        command = max_speed != 0.0
        if not max_dv > 0 or (not holonomic and not max_dtheta > 0) or max_speed < 0:
            raise ValueError(f"the limits must be positive, got max_dv {max_dv}, max_dtheta "
                             f"{max_dtheta}, max_speed {max_speed}")
        self.holonomic = bool(holonomic)
        # command: u gives the velocity command (limits max_speed, max_dtheta) and the step is
        # clipped to max_dv; otherwise u gives the step inside the limits (max_dv, max_dtheta)
        self.command = bool(command)
        self.max_dv = float(max_dv)
        self.max_dtheta = float(max_dtheta)
        self.max_speed = float(max_speed)
        # the range of tanh u on each axis (the holonomic disk's radius on axis 0)
        scale = self.max_speed if command else self.max_dv
        self.scale = scale
        # per-axis ranges of the unicycle; derived from the config, so not saved with the weights
        self.register_buffer("limits", torch.tensor([scale, self.max_dtheta]), persistent=False)

    def forward(self, u: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        if self.holonomic:
            v = state[:, 2:4]
            if not self.command:
                return v + self.max_dv * self.unit(u)
            dv = self.max_speed * self.unit(u) - v
            n = torch.linalg.vector_norm(dv, dim=-1, keepdim=True)
            return v + dv * torch.clamp(self.max_dv / n.clamp_min(_EPS), max=1.0)
        c = self.limits.to(u.dtype) * self.unit(u)
        if not self.command:
            return c
        dv = torch.clamp(c[:, 0:1] - state[:, 5:6], -self.max_dv, self.max_dv)
        return torch.cat([dv, c[:, 1:2]], dim=1)

    def preimage(self, a: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The u (N, 2) whose action is a teacher's action a (N, 2) in the env's units (what
        an unsquashed policy outputs: unicycle (dv, dtheta), holonomic the desired velocity),
        after the env's limits; within 1e-3 of a limit the limit is moved in by 1e-3 so that u
        stays finite. ``command``: the unicycle's target speed is v + dv."""
        bound = 1.0 - _INSIDE
        if self.holonomic:
            v = state[:, 2:4]
            d = a if self.command else a - v
            n = torch.linalg.vector_norm(d, dim=-1, keepdim=True)
            r = torch.atanh(torch.clamp(n / self.scale, max=bound))
            return torch.where(n > _EPS, d * r / n.clamp_min(_EPS), torch.zeros_like(d))
        c = torch.cat([a[:, 0:1] + state[:, 5:6], a[:, 1:2]], 1) if self.command else a
        return torch.atanh(torch.clamp(c / self.limits.to(a.dtype), -bound, bound))

    def unit(self, u: torch.Tensor) -> torch.Tensor:
        """u (N, 2) -> the action it gives as a fraction of each range, before the state's
        offset: unicycle tanh(u) per axis, holonomic tanh(|u|) u / |u| (inside the unit disk)."""
        if not self.holonomic:
            return torch.tanh(u)
        r = torch.linalg.vector_norm(u, dim=-1, keepdim=True)
        # tanh(r) / r -> 1 as r -> 0: the map is smooth through u = 0
        return torch.where(r > _EPS, torch.tanh(r) / r.clamp_min(_EPS), 1.0 - r * r / 3.0) * u

    def log_det(self, u: torch.Tensor) -> torch.Tensor:
        """log |det dg/du| (N,) at u (N, 2), g the map to the action (``command``: to c)."""
        if self.holonomic:
            r = torch.linalg.vector_norm(u, dim=-1)
            t = torch.tanh(r)
            radial = _log_one_minus_tanh2(r)
            across = torch.where(r > _EPS, torch.log(t.clamp_min(1e-30) / r.clamp_min(_EPS)),
                                 -r * r / 3.0)
            return 2.0 * math.log(self.scale) + radial + across
        return (math.log(self.scale) + math.log(self.max_dtheta)
                + _log_one_minus_tanh2(u).sum(-1))


def _log_one_minus_tanh2(x: torch.Tensor) -> torch.Tensor:
    """log(1 - tanh^2 x), stable for large |x|: 2 (log 2 - x - softplus(-2 x))."""
    x = x.abs()
    return 2.0 * (math.log(2.0) - x - nn.functional.softplus(-2.0 * x))


def squash_for(cfg) -> LimitSquash | None:
    """The squash of ``cfg`` (``model.action_dist: squashed`` or ``command``), or None
    (``gaussian``)."""
    if cfg.model.action_dist == "gaussian":
        return None
    s = cfg.env.scenario
    speed = s.robot_max_speed if cfg.model.action_dist == "command" else 0.0
    if s.kinematics == "holonomic":
        return LimitSquash(True, s.robot_max_accel * s.time_step, max_speed=speed)
    return LimitSquash(False, s.unicycle_max_dv, s.unicycle_max_dtheta, max_speed=speed)
