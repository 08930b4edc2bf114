"""The model-based robot as a policy of the episode runner (``pas.eval.episodes``).

``OrcaPolicy("gt-orca", cfg)`` runs the robot's ORCA against every human, ``"obs-orca"`` against
the humans detected in the current observation O_t (their observed positions and
finite-difference velocities), both in the C++ core with ``cfg.robot_orca``.

``Shield(cfg)`` (``model.shield: obs-orca``) turns a learned policy's action into what the robot
is sent: the velocity obs-orca's ORCA step chooses with that action as its preferred velocity.
"""

from __future__ import annotations

import numpy as np

from pas.config import Config, config_to_dict

__all__ = ["OrcaPolicy", "ORCA_METHODS", "Shield", "make_shield"]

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


class Shield:
    """The obs-orca shield of ``model.shield``: a policy's actions (holonomic velocities) in,
    the velocities obs-orca's ORCA step picks with them as preferred velocities out."""

    def __init__(self, cfg: Config):
        if cfg.env.scenario.kinematics != "holonomic":
            raise ValueError("model.shield: obs-orca takes a holonomic robot's action (a "
                             "velocity), but env.scenario.kinematics is "
                             f"{cfg.env.scenario.kinematics!r}; use model.shield: ''")
        self.params = config_to_dict(cfg.robot_orca)

    def __call__(self, env, actions: np.ndarray) -> np.ndarray:
        return env.orca_shield(actions, self.params)


def make_shield(cfg: Config) -> Shield | None:
    """``Shield(cfg)`` when ``cfg.model.shield`` names one, else None."""
    return Shield(cfg) if cfg.model.shield else None
