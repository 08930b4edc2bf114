"""Gymnasium environments over the compiled batched core.

``CrowdVectorEnv`` steps many circle-crossing episodes in one C++ call (GIL released) into
preallocated numpy buffers; ``CrowdNavEnv`` is the single-env view. Both are registered:
``gymnasium.make("pas/CircleCrossing-v0")`` and ``gymnasium.make_vec("pas/CircleCrossing-v0",
num_envs=12)``; ``pas/CircleCrossingTurtlebot-v0`` is the unicycle (Turtlebot 2i) variant.

Observation (a dict):
    grid   (T_O, 100, 100) uint8: the last T_O observation grids O_t, oldest first, robot-centred,
           world-axis-aligned, 0.1 m cells. Codes are twice the value: 0 free, 1 unknown (0.5),
           2 occupied (1). With ``grid_dtype="float16"`` the values 0, 0.5, 1 themselves.
    gt     (T_G, 100, 100), same coding: ground-truth grids G_t (T_G = 1 unless configured).
    state  (4,) float32: robot (x - g_x, y - g_y, v_x, v_y) [m, m/s] in the world frame;
           unicycle: (7,) adding heading [rad], v [m/s], omega [rad/s].
Action (float32, 2):
    holonomic: desired world-frame velocity (v_x, v_y) [m/s]; the env keeps |dv| <= 0.25 m/s per
    step and |v| <= 2 m/s. Unicycle: (dv [m/s], dtheta [rad]) per step, clipped to +-0.1, +-0.25.
Reward:
    +10 on reaching the goal, -5 on collision, 2.5 (d_min - 0.25) when 0 <= d_min < 0.25,
    otherwise 2 (d_goal(t-1) - d_goal(t)); judged on the state after the move.
Episode end:
    terminated on success (robot-goal distance < robot radius) or collision (surface gap < 0);
    truncated after 200 steps (50 s).
Info: ``code`` (INFO_* of ``pas._core``), ``min_dist`` [m], ``swept`` (overlap during the step),
``wall_collision`` (the step's collision was with a wall); at episode ends ``final_obs`` and
``episode`` totals (vector env: SAME_STEP autoreset, masks ``_final_obs`` and ``_episode``).

Walls (``env.scenario.layout`` corridor or corner, or ``env.scenario.obstacles``; docs/walls.md):
static obstacles stop the laser, occlude people and free space behind them, and are occupied in
G_t (cells whose centre is inside) and in O_t (the cells of the laser's returns on them within
the 3 m view); a robot that touches one collides (-5, code collision, ``wall_collision``).
``env_state`` holds the episode's ``walls`` and the route's ``waypoints``.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from pas import _core
from pas.config import ConfigError, EnvConfig, config_from_dict, config_to_dict

__all__ = ["CrowdVectorEnv", "CrowdNavEnv", "grid_values", "make_buffers", "TURTLEBOT_OVERRIDES"]

INFO_NAMES = {
    _core.INFO_NOTHING: "nothing",
    _core.INFO_SUCCESS: "success",
    _core.INFO_COLLISION: "collision",
    _core.INFO_TIMEOUT: "timeout",
    _core.INFO_DISCOMFORT: "discomfort",
}

# The Turtlebot 2i variant (SPEC section 2, upstream values).
TURTLEBOT_OVERRIDES = {
    "env": {"scenario": {
        "kinematics": "unicycle", "robot_max_speed": 0.5, "num_humans": 4,
        "human_radius_min": 0.3, "human_radius_max": 0.3, "human_speed_min": 0.5,
        "human_speed_max": 0.5, "orca_safety_space": 0.25, "spin_penalty": 2.0,
        "back_penalty": 2.0}},
    "robot_orca": {"pref_speed": 0.5},
}


def grid_values(grid: np.ndarray) -> np.ndarray:
    """Grid codes (uint8) or float16 values -> float32 values in {0, 0.5, 1}."""
    if grid.dtype == np.uint8:
        return grid.astype(np.float32) * 0.5
    return grid.astype(np.float32)


def core_params(config: EnvConfig) -> dict:
    """The parameter dict of ``_core.BatchEnv`` for ``config``."""
    return config.core_params()


def make_buffers(num_envs: int, config: EnvConfig, final: bool = True) -> dict[str, np.ndarray]:
    """Output arrays for ``_core.BatchEnv.set_buffers``, one per ``_core.BATCH_BUFFERS`` entry
    (without the ``final_*`` ones unless ``final``)."""
    dims = {"num_envs": num_envs, "obs_frames": config.obs_frames,
            "gt_frames": config.gt_frames, "size": config.grid.size,
            "state_dim": 7 if config.scenario.kinematics == "unicycle" else 4}
    grid = np.uint8 if config.grid_dtype == "uint8" else np.float16
    return {name: np.zeros(tuple(dims[d] for d in shape), grid if dtype == "grid" else dtype)
            for name, dtype, shape, _required in _core.BATCH_BUFFERS
            if final or not name.startswith("final_")}


def _spaces(config: EnvConfig):
    g = config.grid.size
    if config.grid_dtype == "uint8":
        low, high, dt = 0, 2, np.uint8
    else:
        low, high, dt = 0.0, 1.0, np.float16
    unicycle = config.scenario.kinematics == "unicycle"
    sd = 7 if unicycle else 4
    obs = spaces.Dict({
        "grid": spaces.Box(low, high, (config.obs_frames, g, g), dt),
        "gt": spaces.Box(low, high, (config.gt_frames, g, g), dt),
        "state": spaces.Box(-np.inf, np.inf, (sd,), np.float32),
    })
    s = config.scenario
    if unicycle:
        lim = np.array([s.unicycle_max_dv, s.unicycle_max_dtheta], np.float32)
    else:
        lim = np.array([s.robot_max_speed, s.robot_max_speed], np.float32)
    # The env clips any finite action; the box documents the useful range.
    act = spaces.Box(-lim, lim, (2,), np.float32)
    return obs, act


def _resolve(config: EnvConfig | dict | None) -> EnvConfig:
    if config is None:
        return EnvConfig()
    if isinstance(config, EnvConfig):
        return config
    return config_from_dict({"env": config}).env


class CrowdVectorEnv(VectorEnv):
    """``num_envs`` circle-crossing episodes stepped together by the C++ core.

    Env i plays the seeds ``seed_base + i + k * num_envs``, k = 0, 1, ... (training from 2000,
    validation 0..99, test 1000..1499). See the module docstring for the spaces.

    copy: return copies of the observation buffers (true) or the buffers themselves, which the
    next step overwrites (false; what the trainer uses).
    autoreset_mode: SAME_STEP (default: the step that ends an episode returns the next episode's
    first observation, the final one in ``info["final_obs"]``) or NEXT_STEP (that step returns
    the final observation and ``env_state`` shows the final state; the next step resets the env,
    ignoring its action, with reward 0).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: EnvConfig | dict | None = None,
                 seed_base: int = 2000, num_threads: int | None = None, copy: bool = True,
                 autoreset_mode: AutoresetMode = AutoresetMode.SAME_STEP):
        self.config = _resolve(config)
        threads = self.config.num_threads if num_threads is None else num_threads
        try:
            self.core = _core.BatchEnv(int(num_envs), core_params(self.config), int(seed_base),
                                       int(threads))
        except ValueError as e:  # the core's checks (e.g. of the walls), with the key path
            text = str(e)
            sections = ("scenario.", "laser.", "grid.", "detector.")
            raise ConfigError(f"env.{text}" if text.startswith(sections) else f"env: {text}") \
                from None
        self.num_envs = int(num_envs)
        self.buffers = make_buffers(self.num_envs, self.config)
        self.core.set_buffers(self.buffers, self.config.grid_dtype)
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP):
            raise ValueError(f"autoreset_mode must be SAME_STEP or NEXT_STEP, got {mode}")
        self.core.autoreset = mode == AutoresetMode.SAME_STEP
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.single_observation_space, self.single_action_space = _spaces(self.config)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space,
                                                               self.num_envs)
        self._copy = copy
        self._seed_base = int(seed_base)
        self._actions = np.zeros((self.num_envs, 2), np.float32)

    def _obs(self, prefix: str = "") -> dict[str, np.ndarray]:
        b = self.buffers
        o = {"grid": b[prefix + "obs"], "gt": b[prefix + "gt"], "state": b[prefix + "state"]}
        return {k: v.copy() for k, v in o.items()} if self._copy else o

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Restarts every env at seed base ``seed`` (default: the constructor's seed base)."""
        if seed is not None:
            self._seed_base = int(seed)
        self.core.reset(self._seed_base)
        return self._obs(), {}

    def step(self, actions):
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions.shape should be ({self.num_envs}, 2), got {a.shape}")
        np.copyto(self._actions, a, casting="same_kind" if a.dtype.kind == "f" else "unsafe")
        self.core.step(self._actions)
        b = self.buffers
        term = b["terminated"].astype(bool)
        trunc = b["truncated"].astype(bool)
        info: dict[str, Any] = {"code": b["info"].copy(), "min_dist": b["min_dist"].copy(),
                                "swept": b["swept"].astype(bool),
                                "wall_collision": b["wall_collision"].astype(bool)}
        done = term | trunc
        if done.any():
            if self.core.autoreset:
                info["final_obs"] = self._obs("final_")
                info["_final_obs"] = done
            info["episode"] = {
                "r": b["episode_return"].copy(), "l": b["episode_length"].copy(),
                "seed": b["episode_seed"].copy(), "path_length": b["episode_path_length"].copy(),
                "discomfort_steps": b["episode_discomfort_steps"].copy(),
                "swept_collision": b["episode_swept_collision"].astype(bool)}
            info["_episode"] = done
        return self._obs(), b["reward"].copy(), term, trunc, info

    def orca_actions(self, ground_truth: bool, robot_orca: dict | None = None) -> np.ndarray:
        """Actions of the ORCA robot: against every human or only the detected ones."""
        return self.core.orca_actions(bool(ground_truth), robot_orca or {})

    def orca_shield(self, actions: np.ndarray, robot_orca: dict | None = None) -> np.ndarray:
        """The obs-orca shield of `actions` (N, 2) (holonomic velocities): the velocity each env's
        obs-orca ORCA step chooses with the action as its preferred velocity (model.shield)."""
        a = np.ascontiguousarray(np.asarray(actions, np.float32).reshape(self.num_envs, 2))
        return self.core.orca_shield(a, robot_orca or {})

    def env_state(self, i: int) -> dict:
        return self.core.env_state(int(i))

    def close(self, **kwargs):
        self.core = None


class CrowdNavEnv(gymnasium.Env):
    """One circle-crossing episode at a time (see the module docstring for the spaces)."""

    metadata = {"render_modes": []}

    def __init__(self, config: EnvConfig | dict | None = None, seed_base: int = 2000):
        self._vec = CrowdVectorEnv(1, config, seed_base=seed_base, num_threads=1, copy=True)
        self.config = self._vec.config
        self.observation_space = self._vec.single_observation_space
        self.action_space = self._vec.single_action_space
        self._fresh = True  # the core already holds an unplayed episode

    @staticmethod
    def _one(obs: dict) -> dict:
        return {k: v[0] for k, v in obs.items()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._vec.core.reset_env(0, int(seed))
        elif not self._fresh:
            pass  # after an episode end the core has already started the next seed
        self._fresh = False
        return self._one(self._vec._obs()), {"seed": int(self._vec.env_state(0)["seed"])}

    def step(self, action):
        a = np.asarray(action, dtype=np.float32).reshape(1, 2)
        obs, rew, term, trunc, info = self._vec.step(a)
        out_info = {"code": int(info["code"][0]), "min_dist": float(info["min_dist"][0]),
                    "swept": bool(info["swept"][0]),
                    "wall_collision": bool(info["wall_collision"][0])}
        if term[0] or trunc[0]:
            obs = info["final_obs"]
            out_info["episode"] = {k: v[0].item() for k, v in info["episode"].items()}
        return self._one(obs), float(rew[0]), bool(term[0]), bool(trunc[0]), out_info

    def state(self) -> dict:
        return self._vec.env_state(0)


def _register():
    for name, overrides in (("pas/CircleCrossing-v0", {}),
                            ("pas/CircleCrossingTurtlebot-v0", TURTLEBOT_OVERRIDES["env"])):
        if name in gymnasium.registry:
            continue
        kwargs = {"config": overrides} if overrides else {}
        gymnasium.register(id=name, entry_point="pas.sim.envs:CrowdNavEnv",
                           vector_entry_point="pas.sim.envs:CrowdVectorEnv", kwargs=kwargs)


_register()
