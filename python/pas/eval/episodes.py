"""The one deterministic episode runner: validation, ``pas.select`` and ``pas.evaluate`` use it.

    records = run_episodes(env, policy, episodes=100, seed_base=0)
    scores = success_summary(records)       # rates and mean return, as validation logs them

A policy has ``reset(num_envs)``, ``act(env, obs, episode_start) -> (N, 2) float32`` and
``decode(obs)`` (the PaS estimate or None): ``pas.sim.orca_policy.OrcaPolicy`` and
``pas.learn.agent.AgentPolicy``. Env i of ``env`` plays the seeds ``seed_base + i + k * N``;
the episodes counted are those with seeds ``seed_base .. seed_base + episodes - 1``, each played
exactly once whatever N (episodes with later seeds are played, not counted). Every seed gives
the same episode on any batch size, so results do not depend on N.

Numpy only: no torch here (the policy brings it when it needs it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pas import _core

__all__ = ["EpisodeRecord", "EpisodeObserver", "run_episodes", "success_summary"]


@dataclass(frozen=True)
class EpisodeRecord:
    """One counted episode: how it ended and where (the robot state after its last step)."""

    seed: int
    code: int            # _core.INFO_SUCCESS / INFO_COLLISION / INFO_TIMEOUT
    steps: int
    ret: float           # the episode return (the paper's reward)
    path_length: float
    discomfort_steps: int
    swept_collision: bool
    final_goal_dist: float
    final_speed: float
    final_gap: float     # gap to the nearest human after the last step
    min_gap: float       # closest gap of the episode
    wall_collision: bool = False  # the collision was with a wall (static obstacle)


class EpisodeObserver:
    """Hooks into the runner's loop (every method optional to override; all do nothing)."""

    def before_act(self, obs: dict, counted: np.ndarray, t_episode: np.ndarray) -> None:
        """Before each action: `counted` are the envs whose current episode counts,
        `t_episode` (N,) each env's step within its episode."""

    def episode_end(self, env_index: int, counted: bool, record: EpisodeRecord | None) -> None:
        """An episode of env `env_index` ended; `record` when it counts."""


def run_episodes(env, policy, episodes: int, seed_base: int,
                 observer: EpisodeObserver | None = None) -> tuple[list[EpisodeRecord], int]:
    """Plays the seeds ``seed_base .. seed_base + episodes - 1`` on `env` (reset here) with
    `policy`. Returns the counted episodes in the order they ended and the env steps played."""
    observer = observer or EpisodeObserver()
    n = env.num_envs
    limit = seed_base + int(episodes)
    obs, _ = env.reset(seed=seed_base)
    policy.reset(n)
    seeds = seed_base + np.arange(n, dtype=np.int64)
    episode_start = np.ones(n, bool)
    t_episode = np.zeros(n, np.int64)
    min_gap = np.full(n, np.inf)
    records: list[EpisodeRecord] = []
    steps = 0
    while len(records) < episodes:
        observer.before_act(obs, np.flatnonzero(seeds < limit), t_episode)
        actions = policy.act(env, obs, episode_start)
        obs, _, term, trunc, info = env.step(actions)
        steps += n
        done = term | trunc
        np.minimum(min_gap, info["min_dist"], out=min_gap)
        t_episode += 1
        t_episode[done] = 0
        for i in np.flatnonzero(done):
            record = _record(info, i, int(seeds[i]), float(min_gap[i]))
            counted = record.seed < limit
            if counted:
                records.append(record)
            observer.episode_end(int(i), counted, record if counted else None)
            seeds[i] += n
            min_gap[i] = np.inf
        episode_start = done
    return records, steps


def _record(info: dict, i: int, seed: int, min_gap: float) -> EpisodeRecord:
    ep = info["episode"]
    if int(ep["seed"][i]) != seed:
        raise RuntimeError(f"env {i} played seed {int(ep['seed'][i])}, expected {seed}")
    final = info["final_obs"]["state"][i]
    return EpisodeRecord(seed=seed, code=int(info["code"][i]), steps=int(ep["l"][i]),
                         ret=float(ep["r"][i]), path_length=float(ep["path_length"][i]),
                         discomfort_steps=int(ep["discomfort_steps"][i]),
                         swept_collision=bool(ep["swept_collision"][i]),
                         final_goal_dist=float(np.hypot(final[0], final[1])),
                         final_speed=float(np.hypot(final[2], final[3])),
                         final_gap=float(info["min_dist"][i]), min_gap=min_gap,
                         wall_collision=bool(info["wall_collision"][i]))


def success_summary(records: list[EpisodeRecord]) -> dict:
    """Success, collision and timeout rates and the mean return (in the order played), the
    numbers validation logs and ``pas.select`` ranks by."""
    codes = np.asarray([r.code for r in records])
    return {"success_rate": float((codes == _core.INFO_SUCCESS).mean()),
            "collision_rate": float((codes == _core.INFO_COLLISION).mean()),
            "timeout_rate": float((codes == _core.INFO_TIMEOUT).mean()),
            "return": float(np.mean([r.ret for r in records])), "episodes": int(len(codes))}
