"""Recurrent PPO for every learned method (SPEC section 4), one file, top to bottom.

    python -m pas.train --config configs/pas_vae.yaml --out runs/pas_vae
    python -m pas.train --config configs/quick.yaml --out runs/quick --total-steps 1000000
    python -m pas.train --out runs/quick --resume            # continues the same run

Per update: collect ``num_envs x num_steps`` frames with the current policy (latents and actions
sampled), bootstrap timeouts from ``info["final_obs"]`` (or, with ``ppo.bootstrap_timeouts:
false``, end their returns there as upstream did), GAE, then ``update_epochs`` passes over
minibatches of whole-env sequences (the GRU is re-run from each env's stored step-0 hidden state,
reset at episode starts) with the clipped policy and value losses, plus for the VAE methods the
PaS matching loss against the frozen GT-VAE latent of the current G_t, the KL term and the
optional estimation loss through the frozen decoder. With ``model.privileged_critic`` the critic
also reads that latent, in acting, bootstrapping and the update.

The run folder gets: ``config.yaml`` (resolved), ``gt_vae.pt`` (copied, VAE methods),
``latest.pt`` (resumable: model, optimiser, counters, RNG states), ``best.pt`` (best validation
success), ``top/`` (with ``train.keep_top``: the k best validations, for ``python -m pas.select``),
``progress.csv``, ``curves.png``, ``throughput.json`` and TensorBoard logs in ``tb/``.
"""

from __future__ import annotations

import argparse
import collections
import csv
import hashlib
import io
import json
import math
import pickle
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from pas import _core
from pas.learn.agent import (Agent, build_agent, load_gt_vae_weights, resolve_device, resolve_path,
                       weights_file)
from pas.config import Config, ConfigError, config_to_dict, load_config, save_config
from pas.util import atomic_write_bytes
from pas.sim.envs import CrowdVectorEnv
from pas.learn.ppo import (RewardScaler, RolloutStorage, compute_gae, estimation_loss, kl_loss,
                     normalize_advantages, pas_matching_loss, policy_loss, teacher_loss,
                     teacher_weight, value_loss, annealed_lr)
from pas.learn.ppo.storage import grid_to_float
from pas.learn.pretrain_encoder import load_encoder_init

__all__ = ["main", "run_episodes", "save_checkpoint", "PROGRESS_FIELDS"]

PROGRESS_FIELDS = ["update", "global_step", "wall_time", "fps", "success_rate", "collision_rate",
                   "timeout_rate", "episode_return", "episode_length", "train_reward",
                   "reward_scale",
                   "policy_loss", "value_loss", "entropy", "pas_loss", "kl", "est_loss",
                   "approx_kl", "clipfrac", "grad_steps", "log_std", "teacher_loss",
                   "teacher_coef", "lr", "nonfinite_skips", "val_success_rate",
                   "val_collision_rate", "val_timeout_rate", "val_return"]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m pas.train", description=__doc__.split("\n")[0])
    p.add_argument("--config", action="append", default=[],
                   help="YAML of overrides (configs/*.yaml), repeatable, applied in order; with "
                   "--resume the run's "
                   "own config.yaml is used instead")
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--total-steps", type=int, help="override ppo.total_steps")
    p.add_argument("--resume", action="store_true", help="continue from OUT/latest.pt")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="override train.device")
    p.add_argument("--init-from", metavar="CKPT", help="start a new run from the model weights of "
                   "this checkpoint (a run folder's best.pt, or a .pt file): fine-tuning; the "
                   "optimiser, counters and schedule start afresh")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help="config overrides, e.g. ppo.learning_rate=3e-4")
    return p.parse_args(argv)


# ---- helpers (small and pure where possible) --------------------------------------------------


def prepare_out_dir(out: Path) -> None:
    """Creates `out` and proves it is writable now rather than after an hour of training."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_probe"
        probe.write_bytes(b"ok")
        probe.unlink()
        # Temporaries of atomic writes (``.NAME.XXXX.tmp``) cut short by a kill: never read,
        # so they can only pile up. One run owns its folder, so none of them is in flight.
        stale = sorted(out.glob(".*.tmp")) + sorted((out / "top").glob(".*.tmp"))
        for p in stale:
            p.unlink()
    except OSError as e:
        raise SystemExit(f"pas.train: output folder {out} is not writable: {e.strerror or e}")
    if stale:
        print(f"pas.train: removed {len(stale)} unfinished temporary file(s) from {out}",
              file=sys.stderr)


def init_weights_from(model, path: Path) -> dict:
    """Loads the model weights of a checkpoint (a ``.pt`` file, or a run folder: its best.pt,
    else latest.pt) into ``model`` for fine-tuning. The frozen GT-VAE must be the one this run
    was given (``ppo.gt_vae``): a policy matched to another latent space would be meaningless."""
    try:
        if path.is_dir():
            path = weights_file(path)
    except FileNotFoundError as e:
        raise SystemExit(f"pas.train: --init-from {e}") from None
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, pickle.UnpicklingError) as e:
        raise SystemExit(f"pas.train: --init-from {path}: cannot read: {e}") from None
    if not isinstance(ckpt, dict) or "model" not in ckpt:
        raise SystemExit(f"pas.train: --init-from {path}: not a pas.train checkpoint")
    state = ckpt["model"]
    own = model.state_dict()
    for k, v in own.items():
        if k.startswith("gt_vae.") and k in state and not torch.equal(state[k].to(v.dtype), v):
            raise SystemExit(f"pas.train: --init-from {path}: its GT-VAE differs from ppo.gt_vae "
                             f"({k}); give the GT-VAE that policy was trained with")
    try:
        model.load_state_dict(state)
    except RuntimeError as e:
        first = str(e).strip().splitlines()
        raise SystemExit(f"pas.train: --init-from {path}: does not fit this config's model "
                         f"({' '.join(first[:3])[:300]})") from None
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {"checkpoint": str(path), "sha256": digest, "update": int(ckpt.get("update", -1)),
            "global_step": int(ckpt.get("global_step", -1))}


def all_finite(state_dict: dict) -> bool:
    return all(torch.isfinite(v).all() for v in state_dict.values() if v.is_floating_point())


def save_checkpoint(path: Path, payload: dict) -> None:
    """torch.save to memory, then an atomic replace (tmp + fsync + os.replace)."""
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(path, buf.getvalue())


def top_name(global_step: int) -> str:
    return f"step_{global_step:09d}.pt"


class TopCheckpoints:
    """The weights of the k best validations in ``DIR/top/`` (ranked by success, then by step:
    on a tie the later, more trained policy stays). The folder itself is the state, so a resumed
    run carries on with it; files from after the resumed step belong to an abandoned future and
    are removed."""

    def __init__(self, folder: Path, k: int, resumed_step: int | None = None):
        self.folder, self.k = folder, k
        self.ranked: list[tuple[float, int]] = []
        if k <= 0:
            return
        folder.mkdir(exist_ok=True)
        for p in sorted(folder.glob("step_*.pt")):
            ckpt = torch.load(p, map_location="cpu", weights_only=True)
            step = int(ckpt["global_step"])
            if resumed_step is None or step > resumed_step:
                p.unlink()  # a fresh run, or after the checkpoint resumed from
            else:
                self.ranked.append((float(ckpt["val"]["success_rate"]), step))
        self.ranked.sort(reverse=True)

    def offer(self, score: float, payload: dict) -> bool:
        """Keeps `payload` if it ranks among the k best; drops the one it displaces."""
        if self.k <= 0:
            return False
        entry = (score, int(payload["global_step"]))
        ranked = sorted(self.ranked + [entry], reverse=True)
        if entry not in ranked[: self.k]:
            return False
        save_checkpoint(self.folder / top_name(entry[1]), payload)
        for _, step in ranked[self.k:]:
            (self.folder / top_name(step)).unlink(missing_ok=True)
        self.ranked = ranked[: self.k]
        return True


def rng_state() -> dict:
    np_state = np.random.get_state()
    out = {"torch": torch.get_rng_state(),
           "numpy_keys": torch.from_numpy(np_state[1].astype(np.int64)),
           "numpy_pos": int(np_state[2]), "numpy_has_gauss": int(np_state[3]),
           "numpy_cached": float(np_state[4])}
    if torch.cuda.is_available():
        out["cuda"] = torch.cuda.get_rng_state_all()
    return out


def set_rng_state(s: dict) -> None:
    torch.set_rng_state(s["torch"])
    np.random.set_state(("MT19937", s["numpy_keys"].numpy().astype(np.uint32), s["numpy_pos"],
                         s["numpy_has_gauss"], s["numpy_cached"]))
    if "cuda" in s and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(s["cuda"])


@torch.no_grad()
def run_episodes(agent: Agent, env: CrowdVectorEnv, episodes: int, seed_base: int) -> dict:
    """Deterministic episodes on seeds seed_base + i + k * num_envs; the first `episodes` seeds
    are played exactly once when num_envs divides `episodes`. Returns rates and mean return."""
    n = env.num_envs
    per_env = math.ceil(episodes / n)
    obs, _ = env.reset(seed=seed_base)
    hidden = agent.initial_state(n)
    start = np.ones(n, bool)
    count = np.zeros(n, int)
    codes, returns = [], []
    while (count < per_env).any():
        actions, hidden = agent.act(obs, hidden, start, deterministic=True)
        obs, _, term, trunc, info = env.step(actions)
        start = term | trunc
        for i in np.flatnonzero(start):
            if count[i] < per_env and len(codes) < episodes:
                codes.append(int(info["code"][i]))
                returns.append(float(info["episode"]["r"][i]))
            count[i] += 1
    codes = np.asarray(codes)
    return {"success_rate": float((codes == _core.INFO_SUCCESS).mean()),
            "collision_rate": float((codes == _core.INFO_COLLISION).mean()),
            "timeout_rate": float((codes == _core.INFO_TIMEOUT).mean()),
            "return": float(np.mean(returns)), "episodes": int(len(codes))}


def val_num_envs(episodes: int, limit: int) -> int:
    """The largest divisor of `episodes` not above `limit` (so each seed is played once)."""
    return max(d for d in range(1, min(episodes, limit) + 1) if episodes % d == 0)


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
        for r in rows:
            if r.get(name) not in (None, ""):
                xs.append(float(r["global_step"]))
                ys.append(float(r[name]))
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
    ax[1, 1].set_yscale("log")
    ax[1, 1].legend()
    for a in ax.flat:
        a.set_xlabel("env steps")
        a.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    atomic_write_bytes(png_path, buf.getvalue())


class Timer:
    """Accumulates wall time per phase (simulation / inference / update / other)."""

    def __init__(self, sync: bool):
        self.total = collections.defaultdict(float)
        self.sync = sync

    def __call__(self, phase: str):
        timer = self

        class _Ctx:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                if timer.sync:
                    torch.cuda.synchronize()
                timer.total[phase] += time.perf_counter() - self.t0

        return _Ctx()


# ---- the script -------------------------------------------------------------------------------


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    overrides = list(args.set)
    if args.total_steps is not None:
        overrides.append(f"ppo.total_steps={args.total_steps}")
    if args.device is not None:
        overrides.append(f"train.device={args.device}")
    resume = args.resume and (out / "latest.pt").is_file()
    if args.resume and not resume:
        print(f"pas.train: --resume but {out / 'latest.pt'} does not exist: starting fresh",
              file=sys.stderr)
    if resume:
        cfg = load_config([out / "config.yaml"], overrides)
    elif args.config:
        cfg = load_config(args.config, overrides)
    else:
        raise SystemExit("pas.train: --config is required for a new run")
    prepare_out_dir(out)
    ppo, tc = cfg.ppo, cfg.train

    # Seeding, threads, device.
    torch.manual_seed(tc.seed)
    np.random.seed(tc.seed)
    if tc.torch_threads:
        torch.set_num_threads(tc.torch_threads)
    device = resolve_device(tc.device)

    # The frozen GT-VAE travels with the run: copy it in and refer to it relatively.
    agent = build_agent(cfg, device="cpu", load_gt_vae=False)
    model = agent.model
    vae = model.gt_vae is not None
    if vae and not resume:
        if not ppo.gt_vae:
            raise SystemExit(f"pas.train: method {cfg.method} needs ppo.gt_vae (a checkpoint of "
                             f"python -m pas.pretrain)")
        src = resolve_path(ppo.gt_vae, None)
        load_gt_vae_weights(model.gt_vae, src)
        if src.resolve() != (out / "gt_vae.pt").resolve():
            shutil.copyfile(src, out / ".gt_vae.pt.tmp")
            (out / ".gt_vae.pt.tmp").replace(out / "gt_vae.pt")
        cfg = replace(cfg, ppo=replace(cfg.ppo, gt_vae="gt_vae.pt"))
        agent.config = cfg
    # The optional warm-started PaS encoder (ours) travels with the run too.
    if ppo.encoder_init and not resume:
        src = resolve_path(ppo.encoder_init, None)
        try:
            enc_info = load_encoder_init(model.encoder, src)
        except (ConfigError, FileNotFoundError) as e:
            raise SystemExit(f"pas.train: ppo.encoder_init: {e}") from None
        if src.resolve() != (out / "pas_encoder.pt").resolve():
            shutil.copyfile(src, out / ".pas_encoder.pt.tmp")
            (out / ".pas_encoder.pt.tmp").replace(out / "pas_encoder.pt")
        cfg = replace(cfg, ppo=replace(cfg.ppo, encoder_init="pas_encoder.pt"))
        agent.config = cfg
        print(f"pas.train: PaS encoder from {src} (epoch {enc_info.get('epoch')}, validation "
              f"matching loss {enc_info.get('val_pas', float('nan')):.4f})")
    if ppo.freeze_encoder and not (ppo.encoder_init or args.init_from or resume):
        raise SystemExit("pas.train: ppo.freeze_encoder would freeze a random encoder: set "
                         "ppo.encoder_init (python -m pas.pretrain_encoder) or --init-from")
    init_info = None
    if args.init_from and resume:
        print("pas.train: --init-from is ignored with --resume (latest.pt has the weights)",
              file=sys.stderr)
    elif args.init_from:
        init_info = init_weights_from(model, Path(args.init_from))
        atomic_write_bytes(out / "init_from.json", (json.dumps(init_info, indent=2) + "\n").encode())
        print(f"pas.train: initial weights from {init_info['checkpoint']} (update "
              f"{init_info['update']}, step {init_info['global_step']})")
    save_config(cfg, out / "config.yaml")
    agent.device = device
    model.to(device)

    # Envs: training seeds from train_seed_base, validation on the fixed validation seeds.
    N, T = ppo.num_envs, ppo.num_steps
    envs = CrowdVectorEnv(N, cfg.env, seed_base=tc.train_seed_base, copy=False)
    n_val = val_num_envs(cfg.eval.val_episodes, cfg.eval.num_envs)
    val_env = CrowdVectorEnv(n_val, cfg.env, seed_base=cfg.eval.val_seed_base, copy=True)
    key, C = agent.input_key, agent.in_channels
    privileged = cfg.model.privileged_critic  # the critic also reads z_G of G_t (ours)

    def gt_latent_of(gt_codes) -> torch.Tensor:
        """Frozen GT-VAE mean latent of the current G_t, from env grid codes (M, frames, H, W)."""
        return model.gt_latent(grid_to_float(torch.as_tensor(gt_codes[:, -1:], device=device)))

    def refresh_rollout_norm_stats() -> None:
        """The encoder's BatchNorm statistics from every norm_refresh_stride-th rollout step."""
        sub = storage.grid[::ppo.norm_refresh_stride]
        model.refresh_norm_stats(grid_to_float(sub.reshape(-1, C, g, g)))

    @torch.no_grad()
    def rollout_latents() -> torch.Tensor:
        """The rollout's latents (T, N, L) under the current encoder and the stored noise, in
        128-frame chunks like the PaS targets."""
        grids = storage.grid.reshape(T * N, *storage.grid.shape[2:]).split(128)
        noise = (storage.noise.reshape(T * N, -1).split(128) if storage.noise is not None
                 else [None] * len(grids))
        return torch.cat([model.latent(grid_to_float(c), noise=e)[0]
                          for c, e in zip(grids, noise)]).view(T, N, -1)

    # A scheduled log-std (ours) is set before every update and never trained.
    scheduled_std = ppo.log_std_schedule == "linear"
    model.log_std.requires_grad_(not scheduled_std)
    # A frozen encoder (ours) is left out of the optimizer altogether.
    frozen = ppo.freeze_encoder
    enc_ids = {id(p) for p in model.encoder.parameters()}
    trained = [p for p in model.policy_parameters() if not (frozen and id(p) in enc_ids)]
    if frozen:
        model.encoder.requires_grad_(False)
    optimizer = torch.optim.Adam(trained, lr=ppo.learning_rate, eps=ppo.adam_eps)
    # Refreshing the stored latents (ours) only means something when some epochs skip a
    # trained encoder.
    refresh_latents = ppo.refresh_latents
    if refresh_latents and (frozen or ppo.encoder_epochs == 0
                            or ppo.encoder_epochs >= ppo.update_epochs):
        raise ConfigError("ppo.refresh_latents needs a trained encoder that runs in only some "
                          f"epochs (0 < ppo.encoder_epochs < ppo.update_epochs = "
                          f"{ppo.update_epochs}, ppo.freeze_encoder false); got encoder_epochs "
                          f"{ppo.encoder_epochs}, freeze_encoder {str(frozen).lower()}")
    # Gradient clipping: one global norm (upstream). When the encoder runs in only some epochs
    # (encoder_epochs > 0) it is clipped apart from the rest, so that its large auxiliary
    # gradients do not scale the policy's gradient down.
    if frozen or ppo.encoder_epochs == 0:
        clip_groups = [trained]
    else:
        clip_groups = [list(model.encoder.parameters()),
                       [p for p in trained if id(p) not in enc_ids]]
    # The optional privileged teacher (ours): the ORCA robot labels every state the policy visits.
    teacher = ppo.teacher != "none" and ppo.teacher_coef > 0
    if ppo.teacher != "none" and not teacher:
        print(f"pas.train: ppo.teacher is {ppo.teacher} but ppo.teacher_coef is 0: no teacher",
              file=sys.stderr)
    teacher_orca = config_to_dict(cfg.robot_orca)
    grid_dtype = torch.uint8 if cfg.env.grid_dtype == "uint8" else torch.float16
    g = cfg.env.grid.size
    storage = RolloutStorage(T, N, (C, g, g), model.state_dim, model.rnn_hidden,
                             latent_dim=model.latent_dim, gaussian=vae,
                             gt_shape=(1, g, g) if vae else None, grid_dtype=grid_dtype,
                             device=device, teacher=teacher)
    num_updates = math.ceil(ppo.total_steps / (N * T))

    # Counters (all saved in latest.pt).
    update, global_step, best_val, nonfinite_total = 0, 0, -1.0, 0
    episodes_per_env = np.zeros(N, np.int64)
    env_seed_base = tc.train_seed_base
    timer = Timer(sync=device.type == "cuda")
    wall_before = 0.0
    if resume:
        ckpt = torch.load(out / "latest.pt", map_location=device, weights_only=True)
        model.load_state_dict(ckpt["model"])
        optimizer.load_state_dict(ckpt["optimizer"])
        update, global_step = int(ckpt["update"]), int(ckpt["global_step"])
        best_val, nonfinite_total = float(ckpt["best_val"]), int(ckpt["nonfinite_total"])
        # Episodes in flight are not saved: restart every env on seeds never played before.
        env_seed_base = int(ckpt["env_seed_next"])
        wall_before = float(ckpt.get("wall_time", 0.0))
        for k, v in ckpt.get("timer", {}).items():
            timer.total[k] = float(v)
        set_rng_state(ckpt["rng"])
        print(f"pas.train: resumed {out} at update {update}, step {global_step}")
    # Optional weight averaging (ours): an EMA of the weights is what validation plays and
    # best.pt / top/ keep; PPO acts and learns with the trained weights.
    ema = None
    if tc.ema_decay > 0:
        ema = torch.optim.swa_utils.AveragedModel(
            model, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(tc.ema_decay))
        ema_agent = Agent(cfg, ema.module, device=device)
        if resume and "ema" in ckpt:
            ema.load_state_dict(ckpt["ema"])
    # Optional reward scaling (ours): rewards / running std of the discounted return.
    scaler = RewardScaler(N, ppo.gamma) if ppo.norm_reward else None
    if resume and scaler is not None and "reward_scaler" in ckpt:
        scaler.load_state_dict(ckpt["reward_scaler"])
    perm_gen = torch.Generator().manual_seed(tc.seed + update)
    top = TopCheckpoints(out / "top", tc.keep_top, global_step if resume else None)

    from torch.utils.tensorboard import SummaryWriter
    writer = SummaryWriter(str(out / "tb"), purge_step=global_step if resume else None)
    csv_path = out / "progress.csv"
    if not resume or not csv_path.exists():
        with open(csv_path, "w", newline="") as fh:
            csv.writer(fh).writerow(PROGRESS_FIELDS)
    else:  # drop rows logged after the checkpoint we resume from: they will be logged again
        with open(csv_path, newline="") as fh:
            kept = [r for r in csv.DictReader(fh) if int(r["update"]) <= update]
        text = io.StringIO()
        w = csv.DictWriter(text, PROGRESS_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(kept)
        atomic_write_bytes(csv_path, text.getvalue().encode())

    obs, _ = envs.reset(seed=env_seed_base)
    hidden = agent.initial_state(N)
    episode_start = torch.ones(N, device=device)
    if not resume and init_info is None and not ppo.encoder_init:
        # BatchNorm statistics of the very first observations (a warm-started encoder has its own)
        model.refresh_norm_stats(grid_to_float(torch.as_tensor(obs[key][:, -C:], device=device)),
                                 reset=True)
    recent = collections.deque(maxlen=100)  # (code, return, length) of finished episodes
    consecutive_bad = 0
    stats = {}
    fps = 0.0

    def checkpoint_payload():
        return {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                "update": update, "global_step": global_step, "best_val": best_val,
                "nonfinite_total": nonfinite_total,
                "env_seed_next": int(env_seed_base + N * (episodes_per_env.max() + 1)),
                "wall_time": wall_before + time.perf_counter() - t_start,
                "timer": dict(timer.total), "rng": rng_state(),
                **({"reward_scaler": scaler.state_dict()} if scaler is not None else {}),
                **({"ema": ema.state_dict()} if ema is not None else {})}

    from tqdm import tqdm
    bar = tqdm(total=num_updates * N * T, initial=global_step, unit="step", dynamic_ncols=True,
               mininterval=0.1 if sys.stderr.isatty() else 10.0)
    t_start = time.perf_counter()
    steps_at_start = global_step
    while update < num_updates:
        if ppo.anneal_lr:
            lr = annealed_lr(ppo.learning_rate, update, num_updates, ppo.anneal_knee_frac,
                             ppo.anneal_knee_lr)
            for group in optimizer.param_groups:
                group["lr"] = lr
        lr = optimizer.param_groups[0]["lr"]
        if scheduled_std:
            with torch.no_grad():
                model.log_std.fill_(cfg.model.init_log_std + (ppo.final_log_std
                                    - cfg.model.init_log_std) * update / max(num_updates - 1, 1))
        w_teacher = (teacher_weight(ppo.teacher_coef, ppo.teacher_decay_steps, global_step)
                     if teacher else 0.0)

        # ---- collect ---------------------------------------------------------------------------
        model.eval()
        reward_sum = 0.0  # of the unscaled rewards trained on, for the log
        for t in range(T):
            with timer("inference"), torch.no_grad():
                grid_codes = torch.as_tensor(obs[key][:, -C:], device=device)
                storage.grid[t].copy_(grid_codes)
                state = torch.as_tensor(obs["state"], device=device)
                storage.state[t].copy_(state)
                if vae:
                    storage.gt[t].copy_(torch.as_tensor(obs["gt"][:, -1:], device=device))
                z_gt = None
                if privileged:  # the PaS target, computed here because the critic reads it
                    z_gt = gt_latent_of(obs["gt"])
                    storage.gt_latent[t].copy_(z_gt)
                storage.hidden[t].copy_(hidden)
                storage.episode_start[t].copy_(episode_start)
                step = model.step(grid_to_float(grid_codes), state, hidden, episode_start,
                                  privileged=z_gt)
                hidden = step["hidden"]
                storage.actions[t].copy_(step["action"])
                storage.logprobs[t].copy_(step["logprob"])
                storage.values[t].copy_(step["value"])
                storage.latents[t].copy_(step["z"])
                if vae:
                    storage.noise[t].copy_(step["noise"])
                actions = step["action"].cpu().numpy()
            if w_teacher > 0:
                with timer("simulation"):  # ORCA in the C++ core, like the env step
                    command = envs.orca_actions(ppo.teacher == "gt-orca", teacher_orca)
                storage.teacher_actions[t].copy_(torch.as_tensor(command, device=device))
            with timer("simulation"):
                obs, reward, term, trunc, info = envs.step(actions)
            with timer("inference"), torch.no_grad():
                # the reward trained on: the paper's, less the optional per-step time penalty,
                # divided by the optional running return scale
                done = term | trunc
                trained = reward - ppo.time_penalty
                reward_sum += float(np.sum(trained))
                if scaler is not None:
                    trained = scaler.scale(trained, done)
                storage.rewards[t].copy_(torch.as_tensor(trained, dtype=torch.float32,
                                                         device=device))
                storage.dones[t].copy_(torch.as_tensor(done, device=device))
                if not ppo.bootstrap_timeouts:
                    trunc = np.zeros_like(trunc)  # upstream: a timeout is terminal, worth 0
                storage.truncated[t].copy_(torch.as_tensor(trunc, device=device))
                if trunc.any():
                    # A timeout is not terminal: bootstrap from V(final observation), evaluated
                    # with the hidden state that observation would have met (latent mean).
                    idx = np.flatnonzero(trunc)
                    fo = info["final_obs"]
                    fg = grid_to_float(torch.as_tensor(fo[key][idx, -C:], device=device))
                    fs = torch.as_tensor(fo["state"][idx], device=device)
                    z0 = torch.zeros(len(idx), model.latent_dim, device=device) if vae else None
                    fz = gt_latent_of(fo["gt"][idx]) if privileged else None
                    v = model.value(fg, fs, hidden[idx], torch.zeros(len(idx), device=device),
                                    noise=z0, privileged=fz)
                    storage.final_values[t].zero_()
                    storage.final_values[t, torch.as_tensor(idx, device=device)] = v
                episode_start = torch.as_tensor(done, dtype=torch.float32, device=device)
                for i in np.flatnonzero(done):
                    recent.append((int(info["code"][i]), float(info["episode"]["r"][i]),
                                   int(info["episode"]["l"][i])))
                    episodes_per_env[i] += 1
        global_step += N * T

        # ---- advantages ------------------------------------------------------------------------
        with timer("update"), torch.no_grad():
            last_value = model.value(grid_to_float(torch.as_tensor(obs[key][:, -C:], device=device)),
                                     torch.as_tensor(obs["state"], device=device), hidden,
                                     episode_start,
                                     noise=torch.zeros(N, model.latent_dim, device=device)
                                     if vae else None,
                                     privileged=gt_latent_of(obs["gt"]) if privileged else None)
            adv, ret = compute_gae(storage.rewards, storage.values, storage.dones,
                                   storage.truncated, storage.final_values, last_value,
                                   ppo.gamma, ppo.gae_lambda)
            storage.advantages.copy_(normalize_advantages(adv) if ppo.norm_adv else adv)
            storage.returns.copy_(ret)
            if vae and not frozen and not privileged:
                # the PaS target: frozen GT-VAE mean latent of the current G_t (a privileged
                # critic had it computed while acting)
                # In chunks of ~128 frames: ~30% faster than one batch of all on a CPU (cache).
                gts = storage.gt.reshape(T * N, 1, g, g)
                storage.gt_latent.copy_(torch.cat([model.gt_latent(grid_to_float(c))
                                                   for c in gts.split(128)]).view(T, N, -1))

        # ---- PPO epochs over minibatches of whole-env sequences --------------------------------
        with timer("update"):
            sums, counts = collections.defaultdict(float), collections.defaultdict(int)
            kl_stop = False
            norm_refreshed = False
            for epoch in range(ppo.update_epochs):
                if kl_stop:
                    break
                if refresh_latents and epoch == ppo.encoder_epochs:
                    # The encoder has learnt its last for this rollout: take its BatchNorm
                    # statistics and latents now (the noise acted with), so the GRU and heads
                    # learn on the features the next rollout will act on, and the PPO ratio of
                    # these epochs is that of the policy as it will act.
                    refresh_rollout_norm_stats()
                    norm_refreshed = True
                    storage.latents.copy_(rollout_latents())
                # The encoder runs (and learns) in the first encoder_epochs epochs; later epochs
                # reuse the latents acted on -- every epoch when 0 (paper).
                run_encoder = not frozen and (ppo.encoder_epochs == 0
                                              or epoch < ppo.encoder_epochs)
                skip = () if run_encoder else ("grid", "gt")
                for mb in storage.minibatches(ppo.num_minibatches, perm_gen, skip=skip):
                    Tm, B = mb["state"].shape[:2]
                    grids = grid_to_float(mb["grid"]) if run_encoder else None
                    ev = model.evaluate(grids, mb["state"], mb["hidden0"], mb["episode_start"],
                                        mb["actions"], mb["noise"],
                                        latents=None if run_encoder else mb["latents"],
                                        privileged=mb["gt_latent"] if privileged else None)
                    pg_loss, pstats = policy_loss(ev["logprob"], mb["logprobs"], mb["advantages"],
                                                  ppo.clip_coef)
                    # Early stop (ours, off in the paper presets): the weights already moved the
                    # policy this far from the one that acted; no more steps on this rollout.
                    if ppo.target_kl > 0 and float(pstats["approx_kl"]) > 1.5 * ppo.target_kl:
                        kl_stop = True
                        break
                    v_loss = value_loss(ev["value"], mb["values"], mb["returns"], ppo.clip_coef,
                                        ppo.clip_vloss)
                    entropy = ev["entropy"].mean()
                    loss = pg_loss + ppo.vf_coef * v_loss - ppo.ent_coef * entropy
                    t_loss = None
                    if w_teacher > 0:
                        t_loss = teacher_loss(ev["mean"], mb["teacher_actions"])
                        loss = loss + w_teacher * t_loss
                    pas = kl = est = torch.zeros((), device=device)
                    if vae and ev["z"] is not None:
                        pas = pas_matching_loss(ev["z"], mb["gt_latent"].reshape(Tm * B, -1))
                        kl = kl_loss(ev["mu"], ev["logvar"])
                        loss = loss + ppo.pas_coef * pas + ppo.kl_coef * kl
                        if ppo.est_coef > 0:
                            decoded = model.decode(ev["z"])  # frozen weights, gradient to z
                            est = estimation_loss(decoded, grid_to_float(
                                mb["gt"].reshape(Tm * B, 1, g, g)))
                            loss = loss + ppo.est_coef * est
                    # Non-finite loss or gradient: skip this step, never let it touch the weights.
                    optimizer.zero_grad(set_to_none=True)
                    ok = bool(torch.isfinite(loss))
                    if ok:
                        loss.backward()
                        norms = [torch.nn.utils.clip_grad_norm_(group, ppo.max_grad_norm)
                                 for group in clip_groups]
                        ok = all(bool(torch.isfinite(n)) for n in norms)
                    if not ok:
                        optimizer.zero_grad(set_to_none=True)
                        nonfinite_total += 1
                        consecutive_bad += 1
                        if consecutive_bad >= tc.max_nonfinite:
                            bar.close()
                            raise SystemExit(f"pas.train: {consecutive_bad} non-finite losses or "
                                             f"gradients in a row at update {update}: aborting "
                                             f"(last good checkpoint: {out / 'latest.pt'})")
                        continue
                    consecutive_bad = 0
                    optimizer.step()
                    logged = [("policy_loss", pg_loss), ("value_loss", v_loss),
                              ("entropy", entropy), ("approx_kl", pstats["approx_kl"]),
                              ("clipfrac", pstats["clipfrac"])]
                    if vae and ev["z"] is not None:
                        logged += [("pas_loss", pas), ("kl", kl), ("est_loss", est)]
                    if t_loss is not None:
                        logged.append(("teacher_loss", t_loss))
                    for name, v in logged:
                        sums[name] += float(v.detach())
                        counts[name] += 1
            # BatchNorm statistics for the next rollout, from this rollout under the new weights.
            # Every norm_refresh_stride-th step of every env (the quick preset: a quarter of the
            # frames, batch statistics within 0.03 sd / 8% of the whole rollout's, measured by
            # bench/norm_refresh_subsample.py).
            if not frozen and not norm_refreshed:
                refresh_rollout_norm_stats()
            if ema is not None:
                ema.update_parameters(model)
        update += 1
        stats = {k: v / counts[k] for k, v in sums.items()}

        # ---- log -------------------------------------------------------------------------------
        elapsed = time.perf_counter() - t_start
        fps = (global_step - steps_at_start) / max(elapsed, 1e-9)
        bar.update(N * T)
        codes = np.array([c for c, _, _ in recent]) if recent else np.zeros(0)
        row = {"update": update, "global_step": global_step,
               "wall_time": round(wall_before + elapsed, 1), "fps": round(fps, 1),
               "success_rate": float((codes == _core.INFO_SUCCESS).mean()) if len(codes) else "",
               "collision_rate": float((codes == _core.INFO_COLLISION).mean()) if len(codes) else "",
               "timeout_rate": float((codes == _core.INFO_TIMEOUT).mean()) if len(codes) else "",
               "episode_return": float(np.mean([r for _, r, _ in recent])) if recent else "",
               "episode_length": float(np.mean([l for _, _, l in recent])) if recent else "",
               "train_reward": reward_sum / (N * T),
               "reward_scale": scaler.std if scaler is not None else 1.0,
               **stats, "grad_steps": counts["policy_loss"],
               "log_std": float(model.log_std.detach().mean()), "lr": lr,
               "teacher_coef": w_teacher,
               "nonfinite_skips": nonfinite_total}
        postfix = {"sps": f"{fps:.0f}", "succ": f"{row['success_rate'] or 0:.2f}",
                   "pl": f"{stats.get('policy_loss', 0):.3f}",
                   "vl": f"{stats.get('value_loss', 0):.2f}"}
        if "pas_loss" in stats:  # not with a frozen encoder
            postfix["pas"] = f"{stats['pas_loss']:.3f}"
        bar.set_postfix(postfix, refresh=False)

        validate = update % tc.val_interval == 0 or update == num_updates
        if validate:
            played_agent = ema_agent if ema is not None else agent
            played = played_agent.model
            with timer("validation"):
                if ema is not None and not frozen:
                    # BatchNorm statistics of the averaged weights, from the whole last rollout
                    with torch.no_grad():
                        played.refresh_norm_stats(
                            grid_to_float(storage.grid.reshape(-1, C, g, g)), reset=True)
                val = run_episodes(played_agent, val_env, cfg.eval.val_episodes,
                                   cfg.eval.val_seed_base)
            row.update(val_success_rate=val["success_rate"],
                       val_collision_rate=val["collision_rate"],
                       val_timeout_rate=val["timeout_rate"], val_return=val["return"])
            for k, v in val.items():
                writer.add_scalar(f"val/{k}", v, global_step)
            score = val["success_rate"]
            if all_finite(played.state_dict()):
                weights = {"model": played.state_dict(), "update": update,
                           "global_step": global_step, "val": val,
                           **({"ema_decay": tc.ema_decay} if ema is not None else {})}
                if score > best_val:
                    best_val = score
                    save_checkpoint(out / "best.pt", weights)
                top.offer(score, weights)
            bar.write(f"update {update} step {global_step}: validation success "
                      f"{val['success_rate']:.2f} collision {val['collision_rate']:.2f} "
                      f"timeout {val['timeout_rate']:.2f} (best {best_val:.2f})")

        if update % tc.log_interval == 0 or validate:
            for k, v in row.items():
                if k not in ("update", "global_step") and v != "":
                    writer.add_scalar(f"train/{k}" if not k.startswith("val_") else f"val/{k}",
                                      float(v), global_step)
            with open(csv_path, "a", newline="") as fh:
                csv.DictWriter(fh, PROGRESS_FIELDS, extrasaction="ignore").writerow(row)

        if update % tc.checkpoint_interval == 0 or validate:
            if all_finite(model.state_dict()):
                save_checkpoint(out / "latest.pt", checkpoint_payload())
            else:  # cannot happen when every step is checked; never write it anyway
                bar.write("pas.train: non-finite weights, checkpoint not written")
            total = sum(timer.total.values()) or 1.0
            throughput = {"frames_per_s": fps, "global_step": global_step,
                          "device": str(device), "torch_threads": torch.get_num_threads(),
                          "num_envs": N, "num_steps": T, "channels": list(cfg.model.channels),
                          "seconds": dict(timer.total),
                          "share": {k: v / total for k, v in timer.total.items()}}
            atomic_write_bytes(out / "throughput.json", json.dumps(throughput, indent=2).encode())
            if validate:
                plot_curves(csv_path, out / "curves.png")
    bar.close()
    writer.close()
    total = sum(timer.total.values()) or 1.0
    print(f"pas.train: {global_step} steps, {fps:.0f} frames/s; time share "
          + ", ".join(f"{k} {v / total:.0%}" for k, v in sorted(timer.total.items()))
          + f"; best validation success {best_val:.2f}")
    return 0
