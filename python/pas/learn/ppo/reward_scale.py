"""Reward scaling by the running spread of the discounted return (ours; off in the paper presets).

PPO's critic and its value loss see returns of order 10 under the paper's reward (+10 goal,
-5 collision, 2 m of progress per metre). ``ppo.norm_reward`` divides every training reward by
the running standard deviation of the per-env discounted return, the reward scaling studied by
Engstrom et al. (2020, "Implementation matters in deep policy gradients") and shipped as
``NormalizeReward`` in gymnasium. Rewards are only divided, never shifted, so the sign of every
outcome and the optimal policy are unchanged. The critic then learns scaled returns; the
logged episode returns, validation and evaluation keep the paper's reward.
"""
from __future__ import annotations

import numpy as np
from gymnasium.wrappers.utils import RunningMeanStd

__all__ = ["RewardScaler"]


class RewardScaler:
    """Running variance of R_t = gamma * R_{t-1} + r_t per env, reset at every episode end.

    ``scale(reward, done)`` returns ``reward / sqrt(var + eps)`` where ``var`` includes this step's
    returns (gymnasium's ``RunningMeanStd``, the statistics of its ``NormalizeReward``, here
    with no prior count, so that the variance is exactly that of the returns seen).
    """

    def __init__(self, num_envs: int, gamma: float, eps: float = 1e-8):
        if num_envs < 1:
            raise ValueError(f"RewardScaler: num_envs must be >= 1, got {num_envs}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"RewardScaler: gamma must be in [0, 1], got {gamma}")
        self.gamma, self.eps = float(gamma), float(eps)
        self.returns = np.zeros(num_envs, np.float64)
        self._rms = RunningMeanStd(epsilon=0.0, shape=())
        self._rms.var = np.zeros((), np.float64)

    count = property(lambda self: int(round(float(self._rms.count))))
    mean = property(lambda self: float(self._rms.mean))
    var = property(lambda self: float(self._rms.var))

    @property
    def std(self) -> float:
        """The divisor applied to the rewards now."""
        return float(np.sqrt(self.var + self.eps))

    def scale(self, reward: np.ndarray, done: np.ndarray) -> np.ndarray:
        reward = np.asarray(reward, np.float64)
        if reward.shape != self.returns.shape:
            raise ValueError(f"RewardScaler: expected {self.returns.shape[0]} rewards, "
                             f"got shape {reward.shape}")
        self.returns = self.returns * self.gamma + reward
        self._rms.update(self.returns)
        out = reward / self.std
        self.returns[np.asarray(done, bool)] = 0.0
        return out

    def state_dict(self) -> dict:
        return {"returns": self.returns.tolist(), "count": self.count, "mean": self.mean,
                "var": self.var}

    def load_state_dict(self, state: dict) -> None:
        returns = np.asarray(state["returns"], np.float64)
        if returns.shape != self.returns.shape:
            raise ValueError(f"RewardScaler: saved state has {returns.size} envs, "
                             f"this run {self.returns.size}")
        self.returns = returns
        self._rms.count = float(state["count"])
        self._rms.mean = np.float64(state["mean"])
        self._rms.var = np.float64(state["var"])
