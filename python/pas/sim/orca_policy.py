"""The model-based robot as a policy of the episode runner (``pas.eval.episodes``).

``OrcaPolicy("gt-orca", cfg)`` runs the robot's ORCA against every human, ``"obs-orca"`` against
the humans detected in the current observation O_t (their observed positions and
finite-difference velocities), both in the C++ core with ``cfg.robot_orca``.
"""

from __future__ import annotations

import numpy as np

from pas.config import Config, config_to_dict

__all__ = ["OrcaPolicy", "ORCA_METHODS"]

ORCA_METHODS = ("gt-orca", "obs-orca")


class OrcaPolicy:
    """The model-based robot: ORCA against all humans (gt-orca) or the detected ones (obs-orca)."""

    def __init__(self, method: str, cfg: Config):
        if method not in ORCA_METHODS:
            raise ValueError(f"method should be one of {ORCA_METHODS}, got {method!r}")
        self.ground_truth = method == "gt-orca"
        self.params = config_to_dict(cfg.robot_orca)
        self.has_decoder = False

    def reset(self, num_envs: int) -> None:
        pass

    def act(self, env, obs: dict, episode_start: np.ndarray) -> np.ndarray:
        return env.orca_actions(self.ground_truth, self.params)

    def decode(self, obs: dict) -> np.ndarray | None:
        return None
