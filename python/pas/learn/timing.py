"""Training throughput of a config: a short real training (``pas.learn.train``) timed over its
warm loop. ``pas.bench --training`` times a preset with it, ``pas.sweep --bench-training`` the
rows of a sweep file.

``short_run_config`` turns any resolved config into the short run: its total steps rounded up
to at least two updates, one validation episode after the last update only, no checkpoint or
top-k folder inside the run. ``timed_training`` trains it with a GT-VAE of random weights
written to a temporary folder (the same shapes as a trained one, so the same work) and returns
the frames/s between the first and the last update (the first, with its warm-up, is left out)
and the wall-time shares of the phases and of the update's pieces over that window.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

from pas.config import Config, load_config

__all__ = ["PIECES", "short_run_config", "timed_training"]

PIECES = ("pas_targets", "gae", "forward_loss", "backward", "optimizer_step", "norm_refresh")
PHASES = ("inference", "simulation", "update", "wait_actor")


def short_run_config(cfg: Config, steps: int, threads: int | None = None,
                     overrides=()) -> Config:
    """`cfg` (then `overrides`, ``key.path=value``) as a short timed run of about `steps` env
    steps: whole updates, at least two, validated once at the end, never checkpointed."""
    cfg = load_config([], list(overrides), base=cfg)
    frames = cfg.ppo.num_envs * cfg.ppo.num_steps
    updates = max(2, -(-int(steps) // frames))
    sets = [f"ppo.total_steps={updates * frames}", "eval.val_episodes=1", "eval.num_envs=1",
            f"train.val_interval={updates + 1}", f"train.checkpoint_interval={updates + 1}",
            f"train.log_interval={updates + 1}", "train.keep_top=0"]
    if threads is not None:
        sets.append(f"train.torch_threads={threads}")
    return load_config([], sets, base=cfg)


def timed_training(cfg: Config) -> dict:
    """Trains the (short) `cfg` in a temporary folder and times its warm loop (module
    docstring). The training's own output goes to stderr; torch's thread count is put back."""
    import torch

    from pas.learn.models import GTVAE
    from pas.learn.pretrain import save_gt_vae
    from pas.learn.train import train

    threads_before = torch.get_num_threads()
    marks = []

    def on_update(update, global_step, timer, pieces):
        marks.append((time.perf_counter(), global_step, dict(timer.total), dict(pieces.total)))

    try:
        with tempfile.TemporaryDirectory(prefix="pas_bench_") as tmp:
            gt_path = Path(tmp) / "gt_vae.pt"
            cfg = load_config([], [f"ppo.gt_vae={gt_path}"], base=cfg)
            torch.manual_seed(cfg.train.seed)
            save_gt_vae(GTVAE(cfg.model.channels, cfg.model.latent_dim,
                              grid_size=cfg.env.grid.size), gt_path)
            with contextlib.redirect_stdout(sys.stderr):
                result = train(cfg, Path(tmp) / "run", on_update=on_update)
        threads = torch.get_num_threads()
    finally:
        torch.set_num_threads(threads_before)
    (t0, s0, phases0, pieces0), (t1, s1, phases1, pieces1) = marks[0], marks[-1]
    wall = max(t1 - t0, 1e-9)
    share = {p: (phases1.get(p, 0.0) - phases0.get(p, 0.0)) / wall for p in PHASES}
    share.update({p: (pieces1.get(p, 0.0) - pieces0.get(p, 0.0)) / wall for p in PIECES})
    share["other"] = 1.0 - sum(share[p] for p in PHASES)
    return {"train_frames_per_s": (s1 - s0) / wall, "share": share, "warm_seconds": wall,
            "cores": os.cpu_count(), "torch_threads": threads,
            "device": str(result.get("device", cfg.train.device)),
            "steps": s1 - s0, "updates": len(marks) - 1, "num_envs": cfg.ppo.num_envs,
            "num_steps": cfg.ppo.num_steps, "num_minibatches": cfg.ppo.num_minibatches,
            "grid_size": cfg.env.grid.size, "channels": list(cfg.model.channels),
            "async_collect": cfg.train.async_collect,
            "load_average_1min": os.getloadavg()[0]}
