"""PaS encoder warm start (ours, not in the paper): the PaS loss alone, before any RL.

    python -m pas.pretrain_encoder --config configs/quick.yaml \\
        --config configs/pas_encoder_quick.yaml --out runs/pas_encoder_quick [--epochs N] [--device auto]

In the paper the PaS encoder starts random and learns from the RL loss plus the PaS matching
loss ||z^G - z^O||^2 against the frozen GT-VAE. The matching loss needs no policy: the pairs
(O_t, G_t) of any episode are labelled data. This command fits the encoder to them first, so that
PPO starts from latents that already say where the hidden people are:

1. Collect (observation stack O_t, ground-truth grid G_t) pairs from episodes driven by the ORCA
   robot (``pretrain.driver``), on the train / val seed ranges of ``pretrain.*`` (disjoint from
   the RL training and validation seeds).
2. Targets z^G: the frozen GT-VAE's mean latent of each G_t (``ppo.gt_vae``, eval mode).
3. Train ``PaSEncoder`` (``model.channels``, ``model.latent_dim``, T_O input frames) on
   pas_matching_loss(z^O sample, z^G) + ppo.kl_coef * KL, the terms PPO adds for it; Adam
   (``pretrain.learning_rate``, ``pretrain.weight_decay``), batches of ``pretrain.batch_size``.
4. After every epoch: validation matching loss with the latent mean in eval mode, against the
   loss of always predicting the mean target (``val_baseline``); ``pas_encoder.pt`` written
   atomically; ``estimates.png`` (rows of G_t | GT-VAE reconstruction | decoded PaS estimate
   from O_t).

``ppo.encoder_init`` points ``pas.train`` at ``pas_encoder.pt``; ``ppo.freeze_encoder`` then keeps
it fixed (docs/learning.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from pas.learn.agent import load_gt_vae_weights, resolve_path
from pas.config import Config, ConfigError, load_config
from pas.util import atomic_write_bytes
from pas.learn.models import input_channels
from pas.learn.models.encoders import PaSEncoder
from pas.learn.models.vae import GTVAE
from pas.learn.ppo.loss import kl_loss, pas_matching_loss
from pas.learn.ppo.storage import grid_to_float
from pas.learn.pretrain import cli_overrides, collect_frames, prepare_run, save_grid_rows, save_weights

__all__ = ["collect_pairs", "load_encoder_init", "main"]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m pas.pretrain_encoder",
                                description=__doc__.split("\n")[0])
    p.add_argument("--config", action="append", required=True,
                   help="YAML of overrides, repeatable, applied in order (the policy preset, "
                   "then the sizes)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--epochs", type=int, help="override pretrain.epochs")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="override train.device")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help="config overrides (repeatable)")
    return p.parse_args(argv)


def collect_pairs(cfg: Config, episodes: int, seed_base: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(O_t codes (M, T_O, H, W), G_t codes (M, 1, H, W)), uint8, of the same steps of
    `episodes` ORCA-driven episodes (see ``pas.pretrain.collect_frames``)."""
    f = collect_frames(cfg, episodes, seed_base, {"grid": input_channels(cfg), "gt": 1})
    return f["grid"], f["gt"]


@torch.no_grad()
def gt_targets(gt_vae: GTVAE, gts: torch.Tensor, device, chunk: int = 256) -> torch.Tensor:
    gt_vae.eval()
    return torch.cat([gt_vae.encoder(grid_to_float(c.to(device)))[0].cpu()
                      for c in gts.split(chunk)])


@torch.no_grad()
def evaluate_encoder(enc: PaSEncoder, grids: torch.Tensor, targets: torch.Tensor, device,
                     chunk: int = 256) -> float:
    """Mean matching loss of the latent mean (eval mode) over all frames."""
    enc.eval()
    tot = 0.0
    for g, t in zip(grids.split(chunk), targets.split(chunk)):
        mu, _ = enc(grid_to_float(g.to(device)))
        tot += float(pas_matching_loss(mu, t.to(device))) * len(g)
    return tot / len(grids)


@torch.no_grad()
def save_estimates(enc: PaSEncoder, gt_vae: GTVAE, grids: torch.Tensor, gts: torch.Tensor,
                   path: Path, device, n: int = 6) -> None:
    """PNG with n rows: O_t (last frame) | G_t | GT-VAE reconstruction | decoded PaS estimate."""
    enc.eval()
    idx = torch.linspace(0, len(grids) - 1, n).long()
    obs = grid_to_float(grids[idx].to(device))
    gt = grid_to_float(gts[idx].to(device))
    recon = gt_vae.decoder(gt_vae.encoder(gt)[0])
    est = gt_vae.decoder(enc(obs)[0])
    save_grid_rows([obs[:, -1], gt[:, 0], recon[:, 0], est[:, 0]],
                   ["O_t (last frame)", "G_t", "GT-VAE recon.", "PaS estimate"], path)


def save_encoder(enc: PaSEncoder, path: Path, **meta) -> None:
    save_weights(enc.state_dict(), path, "PaS encoder", "encoder", channels=list(enc.channels),
                 in_channels=enc.in_channels, latent_dim=enc.latent_dim, **meta)


def load_encoder_init(encoder: torch.nn.Module, path: str | Path) -> dict:
    """Loads a ``pas.pretrain_encoder`` checkpoint into the policy's encoder, checking that the
    architecture matches. Returns the checkpoint's metadata."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"PaS encoder checkpoint {path} not found (make one with "
                                f"python -m pas.pretrain_encoder)")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated or foreign file
        raise ConfigError(f"{path}: cannot read a PaS encoder checkpoint: {e}") from None
    if not isinstance(ckpt, dict) or "encoder" not in ckpt:
        raise ConfigError(f"{path}: not a python -m pas.pretrain_encoder checkpoint")
    want = (list(getattr(encoder, "channels", ())), encoder.in_channels, encoder.latent_dim)
    got = (list(ckpt.get("channels", ())), ckpt.get("in_channels"), ckpt.get("latent_dim"))
    if not isinstance(encoder, PaSEncoder) or got != want:
        raise ConfigError(f"{path}: encoder (channels, input frames, latent) {got} does not fit "
                          f"this config's {want}")
    encoder.load_state_dict(ckpt["encoder"])
    return {k: v for k, v in ckpt.items() if k != "encoder"}


def main(argv=None) -> int:
    args = parse_args(argv)
    cfg = load_config(args.config, cli_overrides(args))
    if cfg.model.encoder != "vae" or cfg.model.grid_input != "obs":
        raise SystemExit(f"pas.pretrain_encoder: method {cfg.method} has no PaS encoder "
                         f"(model.encoder vae on obs grids)")
    if not cfg.ppo.gt_vae:
        raise SystemExit("pas.pretrain_encoder: ppo.gt_vae (a python -m pas.pretrain "
                         "checkpoint) is needed for the targets")
    pc = cfg.pretrain
    out = Path(args.out)
    device = prepare_run(cfg, out, "pas.pretrain_encoder")

    gt_vae = GTVAE(cfg.model.channels, cfg.model.latent_dim)
    load_gt_vae_weights(gt_vae, resolve_path(cfg.ppo.gt_vae, None))
    gt_vae.to(device).requires_grad_(False)
    enc = PaSEncoder(input_channels(cfg), cfg.model.channels, cfg.model.latent_dim).to(device)

    t0 = time.perf_counter()
    data = {}
    for name, episodes, seed in (("train", pc.train_episodes, pc.train_seed_base),
                                 ("val", pc.val_episodes, pc.val_seed_base)):
        grids, gts = collect_pairs(cfg, episodes, seed)
        data[name] = (grids, gts, gt_targets(gt_vae, gts, device))
    print(f"pas.pretrain_encoder: collected {', '.join(f'{k} {len(v[0])}' for k, v in data.items())} "
          f"frames in {time.perf_counter() - t0:.1f} s")
    grids, _, targets = data["train"]
    steps_per_epoch = len(grids) // pc.batch_size
    if steps_per_epoch == 0:
        raise SystemExit(f"pas.pretrain_encoder: {len(grids)} training frames < batch "
                         f"{pc.batch_size}")
    vg, vgt, vt = data["val"]
    baseline = float(pas_matching_loss(targets.mean(0, keepdim=True).expand_as(vt), vt))

    optimizer = torch.optim.Adam(enc.parameters(), lr=pc.learning_rate,
                                 weight_decay=pc.weight_decay)
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm
    writer = SummaryWriter(str(out / "tb"))
    gen = torch.Generator().manual_seed(cfg.train.seed)
    history = []
    bar = tqdm(range(pc.epochs), unit="epoch", dynamic_ncols=True,
               mininterval=0.1 if sys.stderr.isatty() else 10.0)
    for epoch in bar:
        enc.train()
        perm = torch.randperm(len(grids), generator=gen)
        run = {"pas": 0.0, "kl": 0.0}
        for b in range(steps_per_epoch):
            idx = perm[b * pc.batch_size:(b + 1) * pc.batch_size]
            mu, logvar = enc(grid_to_float(grids[idx].to(device)))
            z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
            pas = pas_matching_loss(z, targets[idx].to(device))
            kl = kl_loss(mu, logvar)
            loss = pas + cfg.ppo.kl_coef * kl
            if not torch.isfinite(loss):
                raise SystemExit(f"pas.pretrain_encoder: non-finite loss at epoch {epoch + 1}")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            run["pas"] += pas.item() / steps_per_epoch
            run["kl"] += kl.item() / steps_per_epoch
        val = evaluate_encoder(enc, vg, vt, device)
        history.append({"epoch": epoch + 1, "train_pas": run["pas"], "train_kl": run["kl"],
                        "val_pas": val})
        writer.add_scalar("train/pas", run["pas"], epoch + 1)
        writer.add_scalar("train/kl", run["kl"], epoch + 1)
        writer.add_scalar("val/pas", val, epoch + 1)
        save_encoder(enc, out / "pas_encoder.pt", epoch=epoch + 1, val_pas=val,
                     val_baseline=baseline)
        save_estimates(enc, gt_vae, vg, vgt, out / "estimates.png", device)
        bar.set_postfix(train=f"{run['pas']:.3f}", val=f"{val:.3f}", refresh=False)
    bar.close()
    writer.close()
    metrics = {"epochs": pc.epochs, "frames": {k: len(v[0]) for k, v in data.items()},
               "val_pas": val, "val_baseline": baseline, "history": history,
               "wall_time_s": time.perf_counter() - t0}
    atomic_write_bytes(out / "metrics.json", json.dumps(metrics, indent=2).encode())
    print(f"pas.pretrain_encoder: validation matching loss {val:.4f} (predicting the mean "
          f"target: {baseline:.4f}); wrote {out / 'pas_encoder.pt'}")
    return 0
