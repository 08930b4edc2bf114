"""GT-VAE pre-training (SPEC section 4, upstream notes 4.7).

    python -m pas.pretrain --config configs/gt_vae.yaml [--config MORE.yaml] --out runs/gt_vae
        [--epochs N] [--device auto] [--set KEY=VALUE ...]

1. Collect ground-truth grids G_t from episodes driven by the ORCA robot that sees every human
   (``pretrain.driver``; upstream: ORCA too), on three disjoint seed ranges: train / val / test
   (``pretrain.*_episodes``, ``pretrain.*_seed_base``; upstream 1000 / 100 / 200 episodes).
   Every step's G_t is kept, from the first observation of an episode to the one before its end.
2. Train the GT-VAE (from random weights, or from ``pretrain.init``'s: fine-tuning a GT-VAE
   of another crowd on this one) on single frames with the ELBO (summed squared error / batch + kl_coef * KL),
   Adam (lr 1e-3, weight decay 1e-5), batch 16, shuffled, last partial batch dropped (upstream).
3. After every epoch: validation loss (eval mode: BatchNorm running statistics, latent mean),
   TensorBoard scalars (losses, training frames/s), ``latest.pt`` (everything ``--resume``
   needs to go on exactly); when it is the best so far ``gt_vae.pt``
   (written atomically) and ``reconstructions.png`` (rows of input | reconstruction). With
   ``pretrain.patience`` the run stops once the validation loss is flat. At the end: test loss
   of the best weights, ``metrics.json`` (with the collection's and the training's frames/s),
   the resolved ``config.yaml``; ``metrics.json`` also has the image similarity of the test
   reconstructions (``test.reconstruction``; a finished run given ``--resume`` scores again).

``gt_vae.pt`` (a dict: model state, channels, latent_dim, grid_size, epoch, val_loss) is what
``ppo.gt_vae`` points the VAE methods at; the channels must match the policy config's.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch

from pas.learn.agent import configure_torch, load_gt_vae_weights, resolve_device
from pas.resources import find_data
from pas.config import Config, ConfigError, config_to_dict, load_config, save_config
from pas.util import PasError, atomic_write_bytes
from pas.sim.envs import CrowdVectorEnv
from pas.learn.models.vae import GTVAE, elbo_loss

__all__ = ["collect_frames", "collect_gt_frames", "evaluate_vae", "fit_vae", "main"]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m pas.pretrain", description=__doc__.split("\n")[0])
    p.add_argument("--config", required=True, action="append",
                   help="YAML of overrides (configs/gt_vae.yaml); repeatable, applied in order "
                        "(e.g. configs/turtlebot.yaml for the unicycle variant's crowd)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--epochs", type=int, help="override pretrain.epochs")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="override train.device")
    p.add_argument("--resume", action="store_true",
                   help="go on from OUT/latest.pt (written after every epoch) with the same "
                        "config: the same epochs, losses and weights as an uninterrupted run")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help="config overrides (repeatable), e.g. pretrain.epochs=20")
    return p.parse_args(argv)


def collect_frames(cfg: Config, episodes: int, seed_base: int, keep: dict[str, int],
                   num_envs: int = 50) -> dict[str, torch.Tensor]:
    """Grids from `episodes` episodes driven by the ORCA robot (``pretrain.driver``) on seeds
    seed_base .. seed_base + episodes - 1 (each exactly once), every step from an episode's
    first observation to the one before its end. keep: observation key -> how many of its
    newest frames, e.g. {"gt": 1}; each comes back as uint8 codes (M, frames, H, W)."""
    n = max(d for d in range(1, min(episodes, num_envs) + 1) if episodes % d == 0)
    per_env = episodes // n
    env = CrowdVectorEnv(n, cfg.env, seed_base=seed_base, copy=False)
    obs, _ = env.reset()
    orca = config_to_dict(cfg.robot_orca)
    ground_truth = cfg.pretrain.driver == "gt-orca"
    count = np.zeros(n, np.int64)
    frames: dict[str, list] = {k: [] for k in keep}
    while (count < per_env).any():
        active = count < per_env
        for k, c in keep.items():
            frames[k].append(obs[k][active, -c:].copy())
        obs, _, term, trunc, _ = env.step(env.orca_actions(ground_truth, orca))
        count += term | trunc
    env.close()
    return {k: torch.from_numpy(np.concatenate(v)) for k, v in frames.items()}


def collect_gt_frames(cfg: Config, episodes: int, seed_base: int, num_envs: int = 50) -> torch.Tensor:
    """G_t codes (M, 1, H, W) uint8 (0 free, 2 occupied) from `episodes` ORCA-driven episodes on
    seeds seed_base .. seed_base + episodes - 1 (each exactly once)."""
    return collect_frames(cfg, episodes, seed_base, {"gt": 1}, num_envs)["gt"]


@torch.no_grad()
def evaluate_vae(model: GTVAE, frames: torch.Tensor, kl_coef: float, device,
                 batch_size: int = 256) -> dict:
    """Mean per-frame ELBO terms over `frames` (uint8 codes) in eval mode."""
    model.eval()
    tot = {"loss": 0.0, "rec": 0.0, "kl": 0.0}
    for i in range(0, len(frames), batch_size):
        x = frames[i:i + batch_size].to(device).float() * 0.5
        recon, mu, logvar = model(x)
        loss, rec, kl = elbo_loss(recon, x, mu, logvar, kl_coef)
        for k, v in (("loss", loss), ("rec", rec), ("kl", kl)):
            tot[k] += float(v) * len(x)
    return {k: v / len(frames) for k, v in tot.items()}


@torch.no_grad()
def reconstruction_is(model: GTVAE, frames: torch.Tensor, device,
                      thresholds: tuple[float, float] = (0.4, 0.6), batch_size: int = 256) -> dict:
    """The image similarity (``pas.eval.metrics``) of the reconstructions of `frames` (uint8
    codes of G_t) against the frames themselves, in eval mode (latent mean): mean and standard
    error over frames of the occupied, free and occupied + free terms, and the share of frames
    whose reconstruction has no occupied cell while the frame has one (a blank decode)."""
    from pas.eval.metrics import OCCUPIED, classify, image_similarity
    model.eval()
    terms: dict[str, list] = {"occupied": [], "free": [], "occupied_free": []}
    blank = 0
    for i in range(0, len(frames), batch_size):
        g = frames[i:i + batch_size, 0].numpy()
        recon = model(frames[i:i + batch_size].to(device).float() * 0.5)[0][:, 0].cpu().numpy()
        sim = image_similarity(recon, g, thresholds=thresholds)
        for k in terms:
            terms[k].append(sim[k])
        has = (g == OCCUPIED).any(axis=(1, 2))
        shows = (classify(recon, thresholds) == OCCUPIED).any(axis=(1, 2))
        blank += int(np.sum(has & ~shows))
    out: dict = {"frames": int(len(frames)), "blank_share": blank / max(len(frames), 1)}
    for k, parts in terms.items():
        v = np.concatenate(parts)
        out[f"is_{k}"] = float(v.mean())
        out[f"is_{k}_se"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else math.nan
    return out


def save_grid_rows(columns: list[torch.Tensor], titles: list[str], path: Path) -> None:
    """PNG of grids in [0, 1]: one column per tensor (n, H, W), one row per sample."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(columns[0])
    fig, ax = plt.subplots(n, len(columns), figsize=(2 * len(columns), 2 * n), squeeze=False)
    for c, (col, title) in enumerate(zip(columns, titles)):
        for r in range(n):
            ax[r, c].imshow(col[r].cpu().numpy(), origin="lower", cmap="gray_r", vmin=0, vmax=1)
            ax[r, c].set_xticks([])
            ax[r, c].set_yticks([])
        ax[0, c].set_title(title, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


@torch.no_grad()
def save_reconstructions(model: GTVAE, frames: torch.Tensor, path: Path, device, n: int = 8) -> None:
    """PNG with n rows: input G_t | reconstruction (eval mode, latent mean)."""
    model.eval()
    idx = torch.linspace(0, len(frames) - 1, n).long()
    x = frames[idx].to(device).float() * 0.5
    recon = model(x)[0]
    save_grid_rows([x[:, 0], recon[:, 0]], ["input G_t", "reconstruction"], path)


def save_weights(state: dict, path: Path, what: str, key: str, **meta) -> None:
    """Writes {key: state, **meta} atomically, refusing non-finite weights."""
    if not all(torch.isfinite(v).all() for v in state.values() if v.is_floating_point()):
        raise RuntimeError(f"{what} weights are not finite: checkpoint not written")
    buf = io.BytesIO()
    torch.save({key: state, **meta}, buf)
    atomic_write_bytes(path, buf.getvalue())


def save_gt_vae(model: GTVAE, path: Path, **meta) -> None:
    save_weights(model.state_dict(), path, "GT-VAE", "model", channels=list(model.channels),
                 latent_dim=model.latent_dim, grid_size=model.grid_size, **meta)


def prepare_run(cfg: Config, out: Path, prog: str) -> torch.device:
    """Output folder with the resolved config, seed, torch threads; returns the device."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        save_config(cfg, out / "config.yaml")
    except OSError as e:
        raise PasError(f"output folder {out} is not writable: {e.strerror or e}") from None
    torch.manual_seed(cfg.train.seed)
    configure_torch(cfg.train.torch_threads)
    return resolve_device(cfg.train.device)


def cli_overrides(args: argparse.Namespace) -> list[str]:
    """--set, --epochs and --device as config overrides."""
    overrides = list(args.set)
    if args.epochs is not None:
        overrides.append(f"pretrain.epochs={args.epochs}")
    if args.device is not None:
        overrides.append(f"train.device={args.device}")
    return overrides


def fit_vae(model: GTVAE, data: dict, pc, device, out: Path, gen: torch.Generator,
            resume: dict | None = None) -> dict:
    """The epochs of ELBO training on data["train"], validated on data["val"] after each.

    ``gt_vae.pt`` and ``reconstructions.png`` follow the best validation loss; with
    ``pc.patience`` the run stops after that many epochs without a relative improvement of
    ``pc.min_delta``. After every epoch ``latest.pt`` holds what an exact resume needs (weights,
    optimiser, RNG states, the best so far); `resume` is such a checkpoint. Returns the last
    epoch's train and val losses, the best (its weights in ``best_state``), the epochs run, why
    it stopped and the training frames per second."""
    from pas.learn.checkpoints import rng_state, save_checkpoint, set_rng_state
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    # fused: one kernel for the whole step, not a loop over the parameters (CPU and CUDA)
    optimizer = torch.optim.Adam(model.parameters(), lr=pc.learning_rate,
                                 weight_decay=pc.weight_decay, fused=True)
    start = int(resume["epoch"]) if resume else 0
    writer = SummaryWriter(str(out / "tb"), purge_step=start + 1 if resume else None)
    # the uint8 frames go to the device once (60k 50 x 50 frames: 150 MB), not batch by batch
    train = data["train"].to(device)
    steps_per_epoch = len(train) // pc.batch_size  # drop_last, as upstream
    if steps_per_epoch == 0:
        raise PasError(f"{len(train)} training frames < batch {pc.batch_size}")
    best = {"best_val_loss": math.inf, "best_epoch": 0, "best_state": None}
    stale, stopped, train_s = 0, "max epochs", 0.0
    run = val = None
    if resume:
        model.load_state_dict(resume["model"])
        optimizer.load_state_dict(resume["optimizer"])
        set_rng_state(resume["rng"], gen)
        best = {"best_val_loss": resume["best_val_loss"], "best_epoch": resume["best_epoch"],
                "best_state": resume["best_state"]}
        stale, train_s = int(resume["stale"]), float(resume["train_s"])
        run, val, stopped = resume["run"], resume["val"], resume["stopped"] or stopped
        fps = steps_per_epoch * pc.batch_size * start / max(train_s, 1e-9)
    finished = bool(resume and resume["stopped"])
    bar = tqdm(range(start, pc.epochs if not finished else start), unit="epoch",
               dynamic_ncols=True, initial=start, total=pc.epochs,
               mininterval=0.1 if sys.stderr.isatty() else 10.0)
    epoch = start - 1
    for epoch in bar:
        t_epoch = time.perf_counter()
        model.train()
        perm = torch.randperm(len(train), generator=gen).to(device)
        run = {"loss": 0.0, "rec": 0.0, "kl": 0.0}
        for b in range(steps_per_epoch):
            x = train[perm[b * pc.batch_size:(b + 1) * pc.batch_size]].to(device).float() * 0.5
            recon, mu, logvar = model(x)
            loss, rec, kl = elbo_loss(recon, x, mu, logvar, pc.kl_coef)
            if not torch.isfinite(loss):
                raise PasError(f"non-finite loss at epoch {epoch + 1}")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            for k, v in (("loss", loss), ("rec", rec), ("kl", kl)):
                run[k] += v.item() / steps_per_epoch
        train_s += time.perf_counter() - t_epoch
        fps = steps_per_epoch * pc.batch_size * (epoch + 1) / train_s
        val = evaluate_vae(model, data["val"], pc.kl_coef, device)
        for k in run:
            writer.add_scalar(f"train/{k}", run[k], epoch + 1)
            writer.add_scalar(f"val/{k}", val[k], epoch + 1)
        writer.add_scalar("train/frames_per_s", fps, epoch + 1)
        if val["loss"] < best["best_val_loss"] * (1 - pc.min_delta):
            stale = 0
        else:
            stale += 1
        if val["loss"] < best["best_val_loss"]:
            best = {"best_val_loss": val["loss"], "best_epoch": epoch + 1,
                    "best_state": {k: v.detach().clone() for k, v in model.state_dict().items()}}
            save_gt_vae(model, out / "gt_vae.pt", epoch=epoch + 1, val_loss=val["loss"])
            save_reconstructions(model, data["val"], out / "reconstructions.png", device)
        bar.set_postfix(train=f"{run['loss']:.1f}", val=f"{val['loss']:.1f}",
                        fps=f"{fps:.0f}", refresh=False)
        done = bool(pc.patience and stale >= pc.patience)
        if done:
            stopped = f"validation loss flat for {pc.patience} epochs"
        save_checkpoint(out / "latest.pt", {
            "model": model.state_dict(), "optimizer": optimizer.state_dict(), "epoch": epoch + 1,
            "rng": rng_state(gen), "best_val_loss": best["best_val_loss"],
            "best_epoch": best["best_epoch"], "best_state": best["best_state"], "stale": stale,
            "train_s": train_s, "run": run, "val": val,
            "stopped": stopped if done or epoch + 1 == pc.epochs else ""})
        if done:
            break
    bar.close()
    writer.close()
    return {"final_train": run, "val": val, **best, "epochs_run": max(epoch + 1, start),
            "stopped": stopped, "train_s": train_s, "train_frames_per_s": fps}


def _check_init(cfg: Config) -> None:
    """pretrain.init must be a GT-VAE of this config's architecture: fails before any work."""
    model = GTVAE(cfg.model.channels, cfg.model.latent_dim, grid_size=cfg.env.grid.size)
    try:
        load_gt_vae_weights(model, find_data(cfg.pretrain.init))
    except FileNotFoundError as e:
        raise PasError(f"pretrain.init: {e}") from None
    except ConfigError as e:
        raise PasError(f"pretrain.init: {e}") from None


def main(argv=None) -> int:
    args = parse_args(argv)
    cfg = load_config(args.config, cli_overrides(args))
    pc = cfg.pretrain
    out = Path(args.out)
    resume = None
    if args.resume:
        from pas.config import config_hash
        from pas.learn.checkpoints import load_checkpoint
        if not (out / "latest.pt").is_file():
            raise PasError(f"--resume: no {out / 'latest.pt'} (nothing to go on from)")
        made = load_config([out / "config.yaml"])
        if config_hash(made) != config_hash(cfg):
            raise PasError(f"--resume: {out / 'config.yaml'} differs from this config; resume "
                           f"with the same --config/--set, or use another --out")
        resume = load_checkpoint(out / "latest.pt", "cpu")
        print(f"pas.pretrain: resuming {out} after epoch {resume['epoch']}")
    if pc.init:
        _check_init(cfg)
    device = prepare_run(cfg, out, "pas.pretrain")

    t0 = time.perf_counter()
    data = {name: collect_gt_frames(cfg, episodes, seed)
            for name, episodes, seed in (("train", pc.train_episodes, pc.train_seed_base),
                                         ("val", pc.val_episodes, pc.val_seed_base),
                                         ("test", pc.test_episodes, pc.test_seed_base))}
    collect_s = time.perf_counter() - t0
    frames = sum(len(v) for v in data.values())
    print(f"pas.pretrain: collected {', '.join(f'{k} {len(v)}' for k, v in data.items())} "
          f"frames in {collect_s:.1f} s ({frames / max(collect_s, 1e-9):.0f} frames/s)")

    model = GTVAE(cfg.model.channels, cfg.model.latent_dim,
                  grid_size=cfg.env.grid.size).to(device)
    if pc.init and resume is None:
        load_gt_vae_weights(model, find_data(pc.init))
        model.train()
        print(f"pas.pretrain: starting from the weights of {pc.init}")
    result = fit_vae(model, data, pc, device, out, torch.Generator().manual_seed(cfg.train.seed),
                     resume)
    model.load_state_dict(result.pop("best_state"))
    test = evaluate_vae(model, data["test"], pc.kl_coef, device)
    test["reconstruction"] = reconstruction_is(model, data["test"], device,
                                               tuple(cfg.eval.is_thresholds))
    metrics = {"epochs": result["epochs_run"], "max_epochs": pc.epochs,
               "frames": {k: len(v) for k, v in data.items()}, **result, "test": test,
               "collect_s": collect_s, "collect_frames_per_s": frames / max(collect_s, 1e-9),
               "wall_time_s": time.perf_counter() - t0,
               "resumed_after_epoch": int(resume["epoch"]) if resume else None}
    atomic_write_bytes(out / "metrics.json", json.dumps(metrics, indent=2).encode())
    val = result["val"]
    print(f"pas.pretrain: {result['epochs_run']} epochs ({result['stopped']}), best val loss "
          f"{result['best_val_loss']:.2f} at epoch {result['best_epoch']} (last: reconstruction "
          f"{val['rec']:.2f}, KL {val['kl']:.1f}), test loss {test['loss']:.2f}, "
          f"{result['train_frames_per_s']:.0f} training frames/s; wrote {out / 'gt_vae.pt'}")
    return 0
