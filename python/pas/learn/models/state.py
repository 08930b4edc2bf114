"""The robot state as the policy reads it (``model.state_frame``).

The env and the driver give the unicycle state in the world frame, (dx, dy, vx, vy, theta, v,
omega) with (dx, dy) the robot's offset from its goal: a policy must then rotate by the raw
heading, which jumps from pi to -pi, to act in its own frame (dv, dtheta). ``robot`` hands it the
same state in the robot's frame instead: the goal offset and the velocity rotated by -theta, the
heading as (cos, sin), then v and omega (8 values). Inside the model, so the export, pas.infer
and the driver stay as they are.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["RobotFrame", "STATE_FRAMES"]

STATE_FRAMES = ("world", "robot")


class RobotFrame(nn.Module):
    """(..., 7) world-frame unicycle state -> (..., 8) robot-frame state (see the module)."""

    out_extra: int = 1  # one value more than it takes: theta becomes (cos, sin)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        dx, dy, vx, vy, th = (state[..., k] for k in range(5))
        c, s = torch.cos(th), torch.sin(th)
        rotated = torch.stack([c * dx + s * dy, c * dy - s * dx, c * vx + s * vy,
                               c * vy - s * vx, c, s], dim=-1)
        return torch.cat([rotated, state[..., 5:]], dim=-1)
