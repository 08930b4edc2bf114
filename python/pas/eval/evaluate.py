"""Evaluate a robot policy on the test episodes with the paper's metrics (SPEC section 5).

Usage::

    python -m pas.evaluate --method gt-orca --episodes 500 --out docs/results/gt_orca.json
    python -m pas.evaluate --method obs-orca --out runs/obs.json --set robot_orca.safety_space=0.2
    python -m pas.evaluate --checkpoint runs/pas_vae --out runs/pas_vae/test.json

Methods: ``gt-orca`` (the ORCA robot sees every human), ``obs-orca`` (only the humans detected in
the current observation O_t, at their observed positions and finite-difference velocities), or a
learned policy from ``--checkpoint DIR`` (deterministic actions, mean latents; the checkpoint's
resolved config is the base that ``--config``/``--set`` override). ``--checkpoint`` also takes
one weights file of a run (``latest.pt``, ``top/step_*.pt``) with the run's ``config.yaml``.

The test episodes are the seeds ``eval.seed_base`` .. ``seed_base + episodes - 1`` (1000..1499).
``num_envs`` envs are stepped together; env i plays the seeds base + i, base + i + num_envs, ...;
episodes with seeds beyond the range are played but not counted. Every seed gives the same
episode whatever the batch size, so results do not depend on ``--num-envs``.

Output: the JSON of SPEC section 5 (rates in [0, 1], times in s, lengths in m, each with ``*_se``),
swept collisions, the image similarity ``is_obs_*`` of the raw observation grid (and ``is_est_*``
of the decoded estimate for VAE checkpoints) on every step, for the estimate also the
occluded-person recall (``occluded_recall``: of the humans of G_t that O_t does not show, the
share the estimate marks occupied; ``occluded_humans_per_frame``; ``est_false_occupied_m2``, the
estimate's occupied area that is free in G_t, per frame; ``pas.eval.metrics``), the wall time,
the command and the config hash; the resolved config goes beside it (``<out stem>.config.yaml``). ``--episodes-csv``
adds one row per episode (``EPISODE_COLUMNS``): its outcome and length, and the robot's distance
to the goal, speed and gap to the nearest human after its last step, which says where timed-out
episodes stall. The files are written atomically; bad arguments, a bad config or an unwritable
output path fail before any work.

With walls (``env.scenario.layout`` corridor or corner, or ``env.scenario.obstacles``) a collision
with a wall counts as a collision, and apart too: ``wall_collision_rate`` (of all episodes, with
``*_se``), ``wall_collisions``, ``wall_collision_seeds`` and a ``wall_collision`` column in the
per-episode rows.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import io
import json
import math
import os
import shlex
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pas.config import Config, config_hash, load_config, save_config
from pas.cli import nonneg_int, positive_int
from pas.eval.episodes import EpisodeObserver, run_episodes
from pas.resources import find_data
from pas.sim.orca_policy import ORCA_METHODS, OrcaPolicy
from pas.util import PasError, atomic_write_bytes

__all__ = ["OrcaPolicy", "make_policy", "run_evaluation", "main", "config_path_for",
           "check_writable", "check_writable_dir"]


# ---- policies -----------------------------------------------------------------------------------
# OrcaPolicy (pas.sim.orca_policy) and AgentPolicy (pas.learn.agent, imported when a checkpoint
# is evaluated: torch is only needed for learned policies).


def check_checkpoint(checkpoint: str) -> None:
    """Fails now (PasError) unless ``--checkpoint`` names a run folder or a weights file."""
    path = find_data(checkpoint)  # as given, else a shipped policy (pas.resources)
    if not (path.is_dir() or path.is_file()):
        raise PasError(f"--checkpoint {checkpoint}: not a run folder or weights file")


def load_checkpoint_agent(checkpoint: str, device: str):
    """``pas.learn.agent.load_agent`` imported lazily (torch is only needed for learned policies)."""
    try:
        from pas.learn.agent import load_agent
    except ImportError as e:
        raise PasError(f"--checkpoint needs pas.learn.agent ({e})") from None
    return load_agent(checkpoint, device)


def make_policy(method: str, cfg: Config, agent=None):
    """The runner's policy: ``AgentPolicy(agent)`` for a learned one, else ``OrcaPolicy``."""
    if agent is not None:
        from pas.learn.agent import AgentPolicy
        return AgentPolicy(agent)
    return OrcaPolicy(method, cfg)


# ---- the evaluation loop ------------------------------------------------------------------------


# One row per episode of ``--episodes-csv``: how it ended, and where (the robot state after its
# last step, before the env resets).
EPISODE_COLUMNS = ("seed", "outcome", "steps", "time_s", "path_length_m", "discomfort_steps",
                   "swept_collision", "final_goal_dist_m", "final_speed_mps", "final_gap_m",
                   "min_gap_m")
# With walls, one more: 1 for a collision with a wall.
WALL_EPISODE_COLUMNS = EPISODE_COLUMNS + ("wall_collision",)


class _ImageSimilarity(EpisodeObserver):
    """The IS of the raw observation grid (and of the decoded estimate, when the policy has
    one) on every ``is_stride``-th step of each counted episode; ticks the progress bar."""

    def __init__(self, policy, num_envs: int, thresholds: tuple, enabled: bool, stride: int,
                 bar, cell_area: float = 0.01):
        from pas.eval.metrics import ISAccumulator, RecallAccumulator
        self.policy, self.thresholds, self.enabled, self.stride = policy, thresholds, enabled, \
            stride
        self.bar = bar
        self.obs, self.est = ISAccumulator(num_envs), ISAccumulator(num_envs)
        self.recall = RecallAccumulator(num_envs, cell_area)  # of the decoded estimate

    def before_act(self, obs: dict, counted: np.ndarray, t_episode: np.ndarray) -> None:
        from pas.eval.metrics import image_similarity, occluded_person_recall
        if not self.enabled:
            return
        scored = counted[t_episode[counted] % self.stride == 0]
        if not scored.size:
            return
        o_t, g_t = obs["grid"][scored, -1], obs["gt"][scored, -1]
        self.obs.add(scored, image_similarity(o_t, g_t, o_t, self.thresholds))
        est = self.policy.decode(obs)
        if est is not None:
            self.est.add(scored, image_similarity(est[scored], g_t, o_t, self.thresholds))
            self.recall.add(scored, occluded_person_recall(est[scored], g_t, o_t,
                                                           self.thresholds))

    def episode_end(self, env_index: int, counted: bool, record) -> None:
        if counted and self.bar is not None:
            self.bar.update(1)
        self.obs.finish(env_index, counted)
        self.est.finish(env_index, counted)
        self.recall.finish(env_index, counted)


def run_evaluation(cfg: Config, policy, episodes: int | None = None, seed_base: int | None = None,
                   num_envs: int | None = None, compute_is: bool = True, is_stride: int = 1,
                   progress: bool = True, per_episode: list | None = None) -> dict[str, Any]:
    """Plays the test seeds and returns the metrics dict (no I/O besides the progress bar).

    With a list as ``per_episode``, one dict per counted episode is appended to it, in seed
    order (``EPISODE_COLUMNS``): where and how each episode ended.

    episodes / seed_base / num_envs default to ``cfg.eval``. The IS is computed on the observation
    every action is taken on (t = 0 .. T-1 of each counted episode, as upstream), or on every
    ``is_stride``-th of them (t = 0, k, 2k, ...).
    """
    from pas import _core
    from pas.sim.envs import INFO_NAMES, CrowdVectorEnv
    from pas.eval.metrics import binomial_se, summarize_episodes

    episodes = cfg.eval.episodes if episodes is None else int(episodes)
    seed_base = cfg.eval.seed_base if seed_base is None else int(seed_base)
    n = min(cfg.eval.num_envs if num_envs is None else int(num_envs), episodes)
    env = CrowdVectorEnv(n, cfg.env, seed_base=seed_base, copy=False)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=episodes, desc=f"eval {cfg.method}", unit="ep", file=sys.stderr,
                   dynamic_ncols=True)
    observer = _ImageSimilarity(policy, n, tuple(cfg.eval.is_thresholds), compute_is, is_stride,
                                bar, cell_area=cfg.env.grid.resolution ** 2)
    t0 = time.perf_counter()
    try:
        played, steps = run_episodes(env, policy, episodes, seed_base, observer)
    finally:
        if bar is not None:
            bar.close()
        env.close()
    wall = time.perf_counter() - t0
    records = {r.seed: r for r in played}

    order = sorted(records)
    ordered = [records[s] for s in order]
    code, length, path, disc, swept = (np.asarray([getattr(r, k) for r in ordered]) for k in (
        "code", "steps", "path_length", "discomfort_steps", "swept_collision"))
    out = summarize_episodes(code, length, path, disc, swept, cfg.env.scenario.time_step,
                             _core.INFO_SUCCESS, _core.INFO_COLLISION, _core.INFO_TIMEOUT)
    if compute_is:
        out.update(observer.obs.summary("is_obs_"))
        if observer.est.steps:
            out.update(observer.est.summary("is_est_"))
            out.update(observer.recall.summary())
        out["is_stride"] = is_stride
    walls = cfg.env.has_walls()
    if walls:
        hit = [r.seed for r in ordered if r.wall_collision]
        out["wall_collision_rate"] = len(hit) / len(ordered)
        out["wall_collision_rate_se"] = binomial_se(out["wall_collision_rate"], len(ordered))
        out["wall_collisions"] = len(hit)
        out["wall_collision_seeds"] = hit
    if per_episode is not None:
        dt = cfg.env.scenario.time_step
        for r in ordered:
            end = (r.final_goal_dist, r.final_speed, r.final_gap, r.min_gap)
            row = dict(zip(EPISODE_COLUMNS, (
                r.seed, INFO_NAMES.get(r.code, str(r.code)), r.steps, round(r.steps * dt, 4),
                round(r.path_length, 4), r.discomfort_steps, int(r.swept_collision),
                *(round(v, 4) for v in end))))
            if walls:
                row["wall_collision"] = int(r.wall_collision)
            per_episode.append(row)
    out["collision_seeds"] = [s for s, c in zip(order, code) if c == _core.INFO_COLLISION]
    out["timeout_seeds"] = [s for s, c in zip(order, code) if c == _core.INFO_TIMEOUT]
    out["seed_base"] = seed_base
    out["num_envs"] = n
    out["steps"] = int(length.sum())
    out["steps_played"] = steps
    out["eval_wall_time_s"] = wall
    return out


# ---- command line -------------------------------------------------------------------------------


def config_path_for(out: Path) -> Path:
    """Where the resolved config of result ``out`` goes: ``<dir>/<stem>.config.yaml``."""
    return out.with_name(out.stem + ".config.yaml")


def check_writable(path: Path, what: str = "--out") -> None:
    """Fails now (PasError) unless file ``path`` can be created or replaced later.

    Creates nothing: a missing parent folder is fine when its nearest existing ancestor is a
    writable folder (the folders are made when the results are written).
    """
    if path.is_dir():
        raise PasError(f"{what} {path}: is a folder, expected a file name")
    check_writable_dir(path.parent, what)


def check_writable_dir(folder: Path, what: str = "--out") -> None:
    """Fails now (PasError) unless files can be written into ``folder`` (made later if needed)."""
    folder = Path(folder)
    if folder.exists():
        if not folder.is_dir():
            raise PasError(f"{what} {folder}: cannot write there: not a folder")
        try:  # the real test (permissions, read-only file systems, quotas)
            fd, probe = tempfile.mkstemp(dir=folder, prefix=".probe.")
            os.close(fd)
            os.unlink(probe)
        except OSError as e:
            raise PasError(f"{what} {folder}: cannot write there: "
                             f"{e.strerror or e}") from None
        return
    ancestor = folder.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise PasError(f"{what} {folder}: cannot write there: {ancestor} is not a "
                         f"folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise PasError(f"{what} {folder}: cannot write there: {ancestor} is not "
                         f"writable")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m pas.evaluate",
        description="Evaluate gt-orca, obs-orca or a checkpoint on the test seeds (SPEC 5).")
    p.add_argument("--method", choices=ORCA_METHODS,
                   help="model-based robot; omit with --checkpoint (its config names the method)")
    p.add_argument("--checkpoint", metavar="DIR|FILE.pt",
                   help="learned policy to evaluate: a run folder (its best.pt, else latest.pt) "
                        "or one of its weights files (latest.pt, top/step_*.pt)")
    p.add_argument("--config", metavar="F", action="append", default=[],
                   help="YAML file of overrides (repeatable, applied in order)")
    p.add_argument("--set", metavar="K=V", action="append", default=[], dest="overrides",
                   help="override one value, e.g. --set robot_orca.safety_space=0.2")
    p.add_argument("--episodes", type=positive_int, help="test episodes (default eval.episodes)")
    p.add_argument("--seed-base", type=nonneg_int, help="first test seed (default eval.seed_base)")
    p.add_argument("--num-envs", type=positive_int, help="envs stepped together (eval.num_envs)")
    p.add_argument("--out", required=True, metavar="FILE.json", help="result JSON")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"),
                   help="torch device for --checkpoint (default train.device)")
    p.add_argument("--threads", type=positive_int, metavar="N",
                   help="torch threads for --checkpoint (default: all cores; give 1 when other "
                        "jobs share the machine: two 2-thread evaluations on 2 cores ran 5x "
                        "slower than two 1-thread ones)")
    p.add_argument("--no-is", action="store_true", help="skip the image similarity")
    p.add_argument("--is-stride", type=positive_int, default=1, metavar="K",
                   help="IS on every K-th step of each episode (default 1: every step)")
    p.add_argument("--episodes-csv", metavar="FILE.csv",
                   help="also write one row per episode: outcome, length, and the robot's goal "
                        "distance, speed and gap to the nearest human at its end")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _jsonable(v):
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None  # undefined (e.g. nav_time without any success): JSON null
    return v


def _ordered(result: dict) -> dict:
    """The SPEC section 5 keys first, in the table's order."""
    head = ["method", "episodes"]
    for k in ("success_rate", "collision_rate", "timeout_rate", "discomfort_rate", "nav_time",
              "path_length", "swept_collision_rate", "swept_only_rate", "wall_collision_rate"):
        head += [k, f"{k}_se"]
    out = {k: result[k] for k in head if k in result}
    out.update({k: v for k, v in result.items() if k not in out})
    return out


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _main(argv)
    except PasError as e:  # a bad argument or config: one line, as before any work
        raise SystemExit(f"error: {e}") from None


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    if (args.method is None) == (args.checkpoint is None):
        _parser().error("give exactly one of --method or --checkpoint")
    out = Path(args.out)
    cfg_out = config_path_for(out)
    check_writable(out)
    episodes_csv = Path(args.episodes_csv) if args.episodes_csv else None
    if episodes_csv is not None:
        check_writable(episodes_csv, "--episodes-csv")
    if cfg_out.is_dir():
        raise PasError(f"--out {out}: {cfg_out} is a folder")

    overrides = list(args.overrides)
    for flag, key in ((args.episodes, "eval.episodes"), (args.seed_base, "eval.seed_base"),
                      (args.num_envs, "eval.num_envs")):
        if flag is not None:
            overrides.append(f"{key}={flag}")
    agent = None
    try:
        if args.checkpoint:
            check_checkpoint(args.checkpoint)
            base = load_config(args.config, overrides)  # validates files and --set first
            device = args.device or base.train.device
            from pas.learn.agent import configure_torch
            configure_torch(args.threads)
            agent = load_checkpoint_agent(args.checkpoint, device)
            cfg = load_config(args.config, overrides, base=agent.config)
        else:
            cfg = load_config(args.config, overrides + [f"method={args.method}"])
    except FileNotFoundError as e:
        raise PasError(str(e)) from None

    method = cfg.method
    policy = make_policy(method, cfg, agent)
    t0, c0 = time.perf_counter(), time.process_time()
    rows: list | None = [] if episodes_csv is not None else None
    result = run_evaluation(cfg, policy, compute_is=not args.no_is, is_stride=args.is_stride,
                            progress=not args.quiet, per_episode=rows)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    result.update(
        method=method,
        checkpoint=str(args.checkpoint) if args.checkpoint else None,
        wall_time_s=wall,
        cpu_time_s=cpu,  # this process only: fairer than wall time on a shared machine
        steps_per_s=result["steps_played"] / wall if wall > 0 else None,
        command="python -m pas.evaluate " + shlex.join(argv),
        config_hash=config_hash(cfg),
        config_file=cfg_out.name,
        created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    )
    result = _ordered(_jsonable(result))
    out.parent.mkdir(parents=True, exist_ok=True)
    save_config(cfg, cfg_out)
    atomic_write_bytes(out, (json.dumps(result, indent=2) + "\n").encode())
    if episodes_csv is not None:
        text = io.StringIO()
        columns = WALL_EPISODE_COLUMNS if cfg.env.has_walls() else EPISODE_COLUMNS
        w = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        episodes_csv.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(episodes_csv, text.getvalue().encode())

    from pas.eval.table import format_table
    print(format_table([result]))
    print(f"\n{result['episodes']} episodes in {wall:.1f} s -> {out} (config: {cfg_out})"
          + (f", per episode: {episodes_csv}" if episodes_csv is not None else ""))
    return 0
