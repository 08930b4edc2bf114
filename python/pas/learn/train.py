"""Recurrent PPO for every learned method (SPEC section 4), top to bottom.

    python -m pas.train --config configs/pas_vae.yaml --out runs/pas_vae
    python -m pas.train --config configs/quick.yaml --out runs/quick --total-steps 1000000
    python -m pas.train --out runs/quick --resume            # continues the same run exactly

Per update: ``RolloutCollector.collect`` (``pas.learn.rollout``) plays ``num_envs x num_steps``
frames with the current policy (latents and actions sampled) into the ``RolloutStorage``,
bootstrapping timeouts from V(final observation); ``compute_advantages`` (``pas.learn.update``)
adds GAE advantages and the PaS targets of the frozen GT-VAE; ``PPOUpdate.run`` makes the epochs
of minibatch steps over whole-env sequences and refreshes the BatchNorm statistics. Every
``val_interval`` updates ``validation_scores`` (``pas.learn.agent``, on the episode runner
``pas.eval.episodes``) plays the validation seeds and ``RunCheckpoints``
(``pas.learn.checkpoints``) keeps the best weights.

The run folder gets: ``config.yaml`` (resolved), ``gt_vae.pt`` (copied, VAE methods),
``latest.pt`` (resumable: model, optimiser, counters, RNG states and every env's episode in
flight, so that a resumed run continues exactly as the uninterrupted one), ``best.pt`` (best
validation success), ``top/`` (with ``train.keep_top``: the k best validations, for
``python -m pas.select``), ``progress.csv``, ``curves.png``, ``throughput.json`` and TensorBoard
logs in ``tb/``. Failures the user must fix raise ``PasError``; ``pas.cli`` reports them.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import io
import json
import math
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from pas.config import Config, ConfigError, load_config, save_config
from pas.learn.agent import (build_agent, configure_torch, largest_divisor, load_gt_vae_weights,
                             resolve_device, resolve_path, validation_scores)
from pas.learn.checkpoints import (PROGRESS_FIELDS, ProgressLog, RunCheckpoints,
                                   load_checkpoint, prepare_out_dir, rng_state, set_rng_state)
from pas.learn.ppo import RolloutStorage, annealed_lr
from pas.learn.ppo.storage import grid_to_float
from pas.learn.rollout import RolloutCollector
from pas.learn.update import (NonFiniteAbort, NonFiniteGuard, PPOUpdate, compute_advantages,
                              make_optimizer)
from pas.resources import data_dir
from pas.sim.envs import CrowdVectorEnv
from pas.util import PasError, atomic_write_bytes

__all__ = ["main", "train", "parse_args", "PROGRESS_FIELDS"]


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m pas.train",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--config", action="append", default=[],
                   help="YAML of overrides (configs/*.yaml), repeatable, applied in order; with "
                   "--resume the run's own config.yaml is used instead")
    parser.add_argument("--out", required=True, help="run folder")
    parser.add_argument("--total-steps", type=int, help="override ppo.total_steps")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/latest.pt")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), help="override train.device")
    parser.add_argument("--async-collect", action="store_true",
                        help="collect the next rollout in an actor thread during each update "
                        "(both cores, policy lag of one update): train.async_collect=true")
    parser.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help="config overrides, e.g. ppo.learning_rate=3e-4")
    return parser.parse_args(argv)


# ---- set-up -----------------------------------------------------------------------------------


def run_config(args: argparse.Namespace) -> tuple[Config, bool]:
    """The run's config (its own config.yaml when resuming) and whether it resumes."""
    out = Path(args.out)
    overrides = list(args.set)
    if args.total_steps is not None:
        overrides.append(f"ppo.total_steps={args.total_steps}")
    if args.device is not None:
        overrides.append(f"train.device={args.device}")
    if args.async_collect:
        overrides.append("train.async_collect=true")
    resume = args.resume and (out / "latest.pt").is_file()
    if args.resume and not resume:
        print(f"pas.train: --resume but {out / 'latest.pt'} does not exist: starting fresh",
              file=sys.stderr)
    if resume:
        return load_config([out / "config.yaml"], overrides), True
    if not args.config:
        raise PasError("--config is required for a new run")
    return load_config(args.config, overrides), False


def check_encoder_teachers(cfg: Config, model) -> None:
    """Refuses ``ppo.rl_trains_encoder: false`` for a CNN encoder: nothing else would train it."""
    if not model.is_gaussian and not cfg.ppo.rl_trains_encoder:
        raise PasError(f"ppo.rl_trains_encoder false: method {cfg.method}'s CNN encoder would "
                       f"learn from nothing (only VAE encoders have PaS losses)")


def matching_gt_vae_presets(cfg: Config) -> list[str]:
    """The shipped pre-training presets (configs/gt_vae*.yaml) whose GT-VAE fits ``cfg``: the same
    grid size, channels and latent size."""
    out = []
    for f in sorted((data_dir() / "configs").glob("gt_vae*.yaml")):
        try:
            c = load_config([f])
        except (ConfigError, OSError):
            continue
        if (c.env.grid.size, tuple(c.model.channels), c.model.latent_dim) == (
                cfg.env.grid.size, tuple(cfg.model.channels), cfg.model.latent_dim):
            out.append(f"configs/{f.name}")
    return out


def check_gt_vae_source(cfg: Config, model, resume: bool = False) -> None:
    """Fails before the run folder is made when a VAE method's ``ppo.gt_vae`` is unset or
    missing, naming the pre-training command whose GT-VAE fits this config (a resumed run has
    its own copy)."""
    if model.gt_vae is None or resume:
        return
    src = resolve_path(cfg.ppo.gt_vae, None) if cfg.ppo.gt_vae else None
    if src is not None and src.is_file():
        return
    presets = matching_gt_vae_presets(cfg)
    dest = src.parent if src is not None and src.name == "gt_vae.pt" else Path("runs/gt_vae")
    how = (f"pre-train it first: python -m pas.pretrain --config {presets[0]} --out {dest}"
           + (f" (or {', '.join(presets[1:])})" if len(presets) > 1 else "")
           if presets else "pre-train one with python -m pas.pretrain on this config's grid, "
           "channels and latent size")
    what = f"ppo.gt_vae {cfg.ppo.gt_vae}: no such file" if cfg.ppo.gt_vae else "ppo.gt_vae is unset"
    raise PasError(f"method {cfg.method} needs a GT-VAE checkpoint; {what}. {how}, or give one "
                   f"with --set ppo.gt_vae=PATH")


def install_gt_vae(cfg: Config, model, out: Path) -> Config:
    """Loads the frozen GT-VAE of a VAE method and copies it into the run folder, so that the
    run refers to it relatively (``ppo.gt_vae: gt_vae.pt``)."""
    if model.gt_vae is None:
        return cfg
    if not cfg.ppo.gt_vae:
        raise PasError(f"method {cfg.method} needs ppo.gt_vae (a checkpoint of "
                       f"python -m pas.pretrain)")
    src = resolve_path(cfg.ppo.gt_vae, None)
    load_gt_vae_weights(model.gt_vae, src)
    if src.resolve() != (out / "gt_vae.pt").resolve():
        shutil.copyfile(src, out / ".gt_vae.pt.tmp")
        (out / ".gt_vae.pt.tmp").replace(out / "gt_vae.pt")
    return replace(cfg, ppo=replace(cfg.ppo, gt_vae="gt_vae.pt"))


def new_storage(cfg: Config, model, device: torch.device) -> RolloutStorage:
    size = cfg.env.grid.size
    vae = model.gt_vae is not None
    return RolloutStorage(cfg.ppo.num_steps, cfg.ppo.num_envs, (model.in_channels, size, size),
                          model.state_dim, model.rnn_hidden, latent_dim=model.latent_dim,
                          reads_dim=model.reads_dim, teacher=bool(cfg.ppo.imitation),
                          prior=bool(cfg.model.prior),
                          gaussian=vae, gt_shape=(1, size, size) if vae else None,
                          grid_dtype=torch.uint8 if cfg.env.grid_dtype == "uint8"
                          else torch.float16, device=device)


def set_learning_rate(optimizer, ppo, update: int, num_updates: int) -> float:
    """The annealed rate of this update (``ppo.anneal_lr``), else the constant one."""
    if ppo.anneal_lr:
        lr = annealed_lr(ppo.learning_rate, update, num_updates, ppo.anneal_knee_frac,
                         ppo.anneal_knee_lr)
        for group in optimizer.param_groups:
            group["lr"] = lr
    return optimizer.param_groups[0]["lr"]


def imitation_weight(ppo, update: int, num_updates: int) -> float:
    """The weight of the imitation loss in this update (``ppo.imitation``): imitation_coef,
    decaying linearly to 0 at imitation_frac of the updates; 0 without a teacher."""
    if not ppo.imitation:
        return 0.0
    return float(ppo.imitation_coef) * max(0.0, 1.0 - update / (ppo.imitation_frac * num_updates))


def set_schedules(optimizer, updater, ppo, update: int, num_updates: int) -> float:
    """This update's learning rate (returned) and imitation weight."""
    updater.imitation_coef = imitation_weight(ppo, update, num_updates)
    return set_learning_rate(optimizer, ppo, update, num_updates)


class Timer:
    """Accumulates wall time per phase (simulation / inference / update / validation)."""

    def __init__(self, sync: bool, totals: dict | None = None):
        self.total = collections.defaultdict(float, totals or {})
        self.sync = sync

    @contextlib.contextmanager
    def __call__(self, phase: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            if self.sync:
                torch.cuda.synchronize()
            self.total[phase] += time.perf_counter() - t0


def plot_curves(csv_path: Path, png_path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return

    def col(name):
        xs, ys = [], []
        for row in rows:
            if row.get(name) not in (None, ""):
                xs.append(float(row["global_step"]))
                ys.append(float(row[name]))
        return xs, ys

    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    for name, label in (("success_rate", "train (last 100 episodes)"),
                        ("val_success_rate", "validation")):
        ax[0, 0].plot(*col(name), label=label, marker="o" if name.startswith("val") else None)
    ax[0, 0].set_title("success rate")
    ax[0, 0].set_ylim(0, 1)
    ax[0, 0].legend()
    ax[0, 1].plot(*col("episode_return"), label="train")
    ax[0, 1].plot(*col("val_return"), "o-", label="validation")
    ax[0, 1].set_title("episode return")
    ax[0, 1].legend()
    for name in ("policy_loss", "value_loss"):
        ax[1, 0].plot(*col(name), label=name)
    ax[1, 0].set_title("PPO losses")
    ax[1, 0].legend()
    for name in ("pas_loss", "kl", "est_loss"):
        xs, ys = col(name)
        if any(ys):
            ax[1, 1].plot(xs, ys, label=name)
    ax[1, 1].set_title("auxiliary losses")
    if ax[1, 1].lines:  # the FE methods have none
        ax[1, 1].set_yscale("log")
        ax[1, 1].legend()
    for axis in ax.flat:
        axis.set_xlabel("env steps")
        axis.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    atomic_write_bytes(png_path, buf.getvalue())


def write_throughput(out: Path, timer: Timer, pieces: Timer, fps: float, global_step: int,
                     device, cfg: Config) -> None:
    total = sum(timer.total.values()) or 1.0
    throughput = {"frames_per_s": fps, "global_step": global_step, "device": str(device),
                  "torch_threads": torch.get_num_threads(), "num_envs": cfg.ppo.num_envs,
                  "num_steps": cfg.ppo.num_steps, "channels": list(cfg.model.channels),
                  "seconds": dict(timer.total),
                  "share": {phase: secs / total for phase, secs in timer.total.items()},
                  "update_pieces_seconds": dict(pieces.total)}
    atomic_write_bytes(out / "throughput.json", json.dumps(throughput, indent=2).encode())


def log_scalars(writer, row: dict, global_step: int) -> None:
    for name, value in row.items():
        if name not in ("update", "global_step") and value != "":
            writer.add_scalar(f"val/{name}" if name.startswith("val_") else f"train/{name}",
                              float(value), global_step)


# ---- the loop ---------------------------------------------------------------------------------


def train(cfg: Config, out: Path, resume: bool = False, on_update=None,
          async_collect: bool | None = None) -> dict:
    """Trains (or, with `resume`, continues) the run in folder `out`. Returns the last
    progress row, the best validation success and the phase times (``timer``; the update's
    pieces in ``update_pieces``). `on_update(update, global_step, timer, pieces)`, when given,
    is called after every update, before its validation (``pas.bench --training``).
    `async_collect` (default ``train.async_collect``): collect in an actor thread."""
    ppo, tc = cfg.ppo, cfg.train
    async_collect = tc.async_collect if async_collect is None else async_collect
    torch.manual_seed(tc.seed)
    np.random.seed(tc.seed)
    configure_torch(tc.torch_threads)
    device = resolve_device(tc.device)
    agent = build_agent(cfg, device="cpu", load_gt_vae=False)
    model = agent.model
    check_encoder_teachers(cfg, model)
    check_gt_vae_source(cfg, model, resume)  # before the run folder: a refusal leaves nothing
    prepare_out_dir(out)
    if not resume:
        cfg = agent.config = install_gt_vae(cfg, model, out)
    save_config(cfg, out / "config.yaml")
    agent.device = device
    model.to(device)

    N, T = ppo.num_envs, ppo.num_steps
    ckpt = load_checkpoint(out / "latest.pt", device) if resume else None
    timer = Timer(sync=device.type == "cuda", totals=ckpt.get("timer") if ckpt else None)
    pieces = Timer(sync=device.type == "cuda")  # inside "update", this session only
    collector = RolloutCollector(cfg, device, timer)
    val_env = CrowdVectorEnv(largest_divisor(cfg.eval.val_episodes, cfg.eval.num_envs), cfg.env,
                             seed_base=cfg.eval.val_seed_base, copy=True)
    optimizer, clip_groups = make_optimizer(model, ppo)
    storage = new_storage(cfg, model, device)
    generator = torch.Generator().manual_seed(tc.seed)  # shuffles the minibatches
    guard = NonFiniteGuard()
    updater = PPOUpdate(model, optimizer, clip_groups, ppo, generator, guard, timer=pieces)
    num_updates = math.ceil(ppo.total_steps / (N * T))
    update, global_step, wall_before = 0, 0, 0.0
    if ckpt is not None:
        update, global_step, wall_before = resume_from(ckpt, model, optimizer, collector,
                                                       generator, guard, tc.seed)
        print(f"pas.train: resumed {out} at update {update}, step {global_step}")
    else:  # BatchNorm statistics of the very first observations
        model.refresh_norm_stats(grid_to_float(collector.grids()), reset=True)
    background = make_background(cfg, collector, model, device, ckpt, async_collect)
    checkpoints = RunCheckpoints(out, tc.keep_top, ckpt)
    progress = ProgressLog(out / "progress.csv", update if resume else None)
    from torch.utils.tensorboard import SummaryWriter
    writer = SummaryWriter(str(out / "tb"), purge_step=global_step if resume else None)

    from tqdm import tqdm
    bar = tqdm(total=num_updates * N * T, initial=global_step, unit="step", dynamic_ncols=True,
               mininterval=0.1 if sys.stderr.isatty() else 10.0)
    t_start, steps_at_start, fps, row = time.perf_counter(), global_step, 0.0, {}
    while update < num_updates:
        lr = set_schedules(optimizer, updater, ppo, update, num_updates)
        if background is None:
            rollout = collector.collect(model, storage)
        else:  # rollout `update`, acted with the weights before the last update
            with timer("wait_actor"):
                storage, rollout = background.wait()
            if update + 1 < num_updates:
                background.start(model)
        global_step += N * T
        with timer("update"):
            compute_advantages(model, storage, ppo, timer=pieces, targets=background is None)
            try:
                stats = updater.run(storage)
            except NonFiniteAbort as abort:
                bar.close()
                if background is not None:
                    background.finish()
                raise PasError(f"{abort} at update {update}: aborting (last good checkpoint: "
                               f"{out / 'latest.pt'})") from None
        update += 1
        if on_update is not None:
            on_update(update, global_step, timer, pieces)

        elapsed = time.perf_counter() - t_start
        fps = (global_step - steps_at_start) / max(elapsed, 1e-9)
        bar.update(N * T)
        row = {"update": update, "global_step": global_step,
               "wall_time": round(wall_before + elapsed, 1), "fps": round(fps, 1),
               **collector.episode_stats(), "train_reward": rollout["reward_sum"] / (N * T),
               **stats, "log_std": float(model.log_std.detach().mean()), "lr": lr,
               "nonfinite_skips": guard.total}
        bar.set_postfix(progress_postfix(row, fps), refresh=False)

        validate = update % tc.val_interval == 0 or update == num_updates
        if validate:
            with timer("validation"):
                val = validation_scores(agent, val_env, cfg.eval.val_episodes,
                                        cfg.eval.val_seed_base)
            row.update({f"val_{k}": val[k] for k in ("success_rate", "collision_rate",
                                                     "timeout_rate", "return")})
            for name, value in val.items():
                writer.add_scalar(f"val/{name}", value, global_step)
            checkpoints.validated(model.state_dict(), update, global_step, val)
            bar.write(f"update {update} step {global_step}: validation success "
                      f"{val['success_rate']:.2f} collision {val['collision_rate']:.2f} "
                      f"timeout {val['timeout_rate']:.2f} (best {checkpoints.best_val:.2f})")
        if update % tc.log_interval == 0 or validate:
            log_scalars(writer, row, global_step)
            progress.append(row)
        if update % tc.checkpoint_interval == 0 or validate:
            if background is not None:
                background.finish()  # the collector's state at the end of the next rollout
            payload = latest_payload(model, optimizer, update, global_step, guard,
                                     wall_before + time.perf_counter() - t_start, timer,
                                     generator, collector, background)
            if not checkpoints.save_latest(payload):  # cannot happen: every step is checked
                bar.write("pas.train: non-finite weights, checkpoint not written")
            write_throughput(out, timer, pieces, fps, global_step, device, cfg)
            if validate:
                plot_curves(progress.path, out / "curves.png")
    bar.close()
    writer.close()
    return {"row": row, "fps": fps, "global_step": global_step,
            "best_val": checkpoints.best_val, "timer": dict(timer.total),
            "update_pieces": dict(pieces.total), "device": str(device)}


def latest_payload(model, optimizer, update: int, global_step: int, guard: NonFiniteGuard,
                   wall_time: float, timer: Timer, generator: torch.Generator,
                   collector: RolloutCollector, background=None) -> dict:
    """What latest.pt holds: everything an exact resume needs (with async collection also the
    rollout collected during the last update, not yet trained on)."""
    payload = {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
               "update": update, "global_step": global_step,
               "nonfinite_total": guard.total, "nonfinite_in_a_row": guard.in_a_row,
               "wall_time": wall_time, "timer": dict(timer.total), "rng": rng_state(generator),
               "collector": collector.state_dict()}
    pending = background.state_dict() if background is not None else None
    if pending is not None:
        payload["pending_rollout"] = pending
    return payload


def make_background(cfg: Config, collector: RolloutCollector, model, device,
                    ckpt: dict | None, async_collect: bool):
    """The actor thread of ``async_collect`` with an actor model and a second storage, started
    on the first rollout, or holding the rollout of `ckpt` not yet trained on; None for the
    synchronous loop. A run resumed after its last update collects nothing, so that no rollout
    is left in flight when the process exits."""
    from pas.learn.actor import BackgroundCollector
    from pas.learn.models import build_model

    if not async_collect:
        if ckpt is not None and "pending_rollout" in ckpt:
            print("pas.train: latest.pt was written with --async-collect: without it the "
                  "resumed run drops the rollout collected for the next update and continues, "
                  "not exactly", file=sys.stderr)
        return None
    if torch.get_num_threads() != 1:  # two sides with a pool each oversubscribe the cores
        print(f"pas.train: async collection runs one torch thread per side (actor, learner), "
              f"not {torch.get_num_threads()}", file=sys.stderr)
        torch.set_num_threads(1)
    with torch.random.fork_rng(devices=[]):  # its random init must not move the run's RNG
        actor = build_model(cfg).to(device)
    collector.targets_while_acting = True  # the PaS targets on the actor's core
    background = BackgroundCollector(collector, actor, (new_storage(cfg, model, device),
                                                        new_storage(cfg, model, device)))
    background.sync_weights(model)
    if ckpt is not None and "pending_rollout" in ckpt:
        background.load_state_dict(ckpt["pending_rollout"])
    elif ckpt is None or ckpt["update"] < math.ceil(cfg.ppo.total_steps / (
            cfg.ppo.num_envs * cfg.ppo.num_steps)):  # the last update leaves none in flight
        if ckpt is not None:
            print("pas.train: async collection resumed from a checkpoint of a synchronous run: "
                  "it continues, not exactly as either run would have", file=sys.stderr)
        background.start(model)
    return background


def resume_from(ckpt: dict, model, optimizer, collector: RolloutCollector,
                generator: torch.Generator, guard: NonFiniteGuard,
                seed: int) -> tuple[int, int, float]:
    """Restores a latest.pt: weights, optimiser, RNG states, the envs' episodes in flight.
    Returns the update, the env step and the wall time it was taken at."""
    model.load_state_dict(ckpt["model"])
    optimizer.load_state_dict(ckpt["optimizer"])
    guard.total = int(ckpt["nonfinite_total"])
    guard.in_a_row = int(ckpt.get("nonfinite_in_a_row", 0))
    if "collector" in ckpt:
        collector.load_state_dict(ckpt["collector"])
    else:  # a checkpoint of an older pas: its episodes in flight are lost, start on new seeds
        print("pas.train: latest.pt has no episodes in flight (written by an older pas): the "
              "envs restart on new seeds, the run does not continue exactly", file=sys.stderr)
        collector.restart(int(ckpt["env_seed_next"]))
    set_rng_state(ckpt["rng"], generator if "generator" in ckpt["rng"] else None)
    if "generator" not in ckpt["rng"]:
        generator.manual_seed(seed + int(ckpt["update"]))
    return int(ckpt["update"]), int(ckpt["global_step"]), float(ckpt.get("wall_time", 0.0))


def progress_postfix(row: dict, fps: float) -> dict:
    postfix = {"sps": f"{fps:.0f}", "succ": f"{row['success_rate'] or 0:.2f}",
               "pl": f"{row.get('policy_loss', 0):.3f}", "vl": f"{row.get('value_loss', 0):.2f}"}
    if "pas_loss" in row:
        postfix["pas"] = f"{row['pas_loss']:.3f}"
    return postfix


def main(argv=None) -> int:
    args = parse_args(argv)
    cfg, resume = run_config(args)
    result = train(cfg, Path(args.out), resume)
    total = sum(result["timer"].values()) or 1.0
    print(f"pas.train: {result['global_step']} steps, {result['fps']:.0f} frames/s; time share "
          + ", ".join(f"{phase} {secs / total:.0%}"
                     for phase, secs in sorted(result["timer"].items()))
          + f"; best validation success {result['best_val']:.2f}")
    return 0
