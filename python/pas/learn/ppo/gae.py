"""Generalised advantage estimation with time-limit bootstrapping (a pure function)."""

from __future__ import annotations

import torch

__all__ = ["compute_gae"]


def compute_gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor,
                truncated: torch.Tensor, final_values: torch.Tensor, last_value: torch.Tensor,
                gamma: float, gae_lambda: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns of a rollout (Schulman et al. 2016, eq. 16).

    rewards, values: (T, N), r_t and V(s_t) for the step taken at t.
    dones: (T, N) 1 where the episode ended at step t (terminated or truncated); the next row then
        belongs to a new episode and nothing flows across.
    truncated: (T, N) 1 where the episode was cut by the time limit at step t; its continuation
        value is V(s_final) = final_values[t] instead of 0 (a timeout is not a terminal state).
    final_values: (T, N) V of the final observation where truncated (ignored elsewhere).
    last_value: (N,) V(s_T) of the observation after the rollout, used where the last step is
        not done.

    delta_t = r_t + gamma * V_next - V(s_t), with V_next = V(s_{t+1}) when not done, final_values[t]
    when truncated, 0 when terminated; A_t = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}.
    Returns (advantages, returns = advantages + values), both (T, N).
    """
    T = rewards.shape[0]
    dones = dones.to(rewards.dtype)
    truncated = truncated.to(rewards.dtype)
    advantages = torch.zeros_like(rewards)
    next_adv = torch.zeros_like(last_value)
    for t in reversed(range(T)):
        next_value = last_value if t == T - 1 else values[t + 1]
        next_value = (1.0 - dones[t]) * next_value + truncated[t] * final_values[t]
        delta = rewards[t] + gamma * next_value - values[t]
        next_adv = delta + gamma * gae_lambda * (1.0 - dones[t]) * next_adv
        advantages[t] = next_adv
    return advantages, advantages + values
