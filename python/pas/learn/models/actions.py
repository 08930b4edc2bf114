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
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["LimitSquash", "squash_for"]

_EPS = 1e-6


class LimitSquash(nn.Module):
    """u (N, 2) and the robot state s (N, S) -> the env's action (N, 2) inside the limits."""

    def __init__(self, holonomic: bool, max_dv: float, max_dtheta: float = 0.0):
        super().__init__()
        if not max_dv > 0 or (not holonomic and not max_dtheta > 0):
            raise ValueError(f"the limits must be positive, got max_dv {max_dv}, max_dtheta "
                             f"{max_dtheta}")
        self.holonomic = bool(holonomic)
        self.max_dv = float(max_dv)
        self.max_dtheta = float(max_dtheta)
        # per-axis limits of the unicycle; derived from the config, so not saved with the weights
        self.register_buffer("limits", torch.tensor([self.max_dv, self.max_dtheta]),
                             persistent=False)

    def forward(self, u: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        if self.holonomic:
            r = torch.linalg.vector_norm(u, dim=-1, keepdim=True)
            # tanh(r) / r -> 1 as r -> 0: the map is smooth through u = 0
            scale = torch.where(r > _EPS, torch.tanh(r) / r.clamp_min(_EPS), 1.0 - r * r / 3.0)
            return state[:, 2:4] + self.max_dv * scale * u
        return self.limits.to(u.dtype) * torch.tanh(u)

    def log_det(self, u: torch.Tensor) -> torch.Tensor:
        """log |det dg/du| (N,) at u (N, 2)."""
        if self.holonomic:
            r = torch.linalg.vector_norm(u, dim=-1)
            t = torch.tanh(r)
            radial = _log_one_minus_tanh2(r)
            across = torch.where(r > _EPS, torch.log(t.clamp_min(1e-30) / r.clamp_min(_EPS)),
                                 -r * r / 3.0)
            return 2.0 * math.log(self.max_dv) + radial + across
        return (math.log(self.max_dv) + math.log(self.max_dtheta)
                + _log_one_minus_tanh2(u).sum(-1))


def _log_one_minus_tanh2(x: torch.Tensor) -> torch.Tensor:
    """log(1 - tanh^2 x), stable for large |x|: 2 (log 2 - x - softplus(-2 x))."""
    x = x.abs()
    return 2.0 * (math.log(2.0) - x - nn.functional.softplus(-2.0 * x))


def squash_for(cfg) -> LimitSquash | None:
    """The squash of ``cfg`` (``model.action_dist: squashed``), or None (``gaussian``)."""
    if cfg.model.action_dist != "squashed":
        return None
    s = cfg.env.scenario
    if s.kinematics == "holonomic":
        return LimitSquash(True, s.robot_max_accel * s.time_step)
    return LimitSquash(False, s.unicycle_max_dv, s.unicycle_max_dtheta)
