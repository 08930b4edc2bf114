"""How much of the GT-VAE latent a PaS encoder infers, and what its decoded estimate is worth.

    python bench/pas_latent.py --run RUN [--run RUN2 ...] [--fit-epochs 2] [--out F.json]

On grids of ORCA-driven episodes (the GT-VAE's pre-training driver, ``pretrain.driver``; test
seeds 800000 on, train seeds 700000 on for the fitted baseline), for each run folder (a VAE
method's, e.g. ``docs/results/paper_table/sweep/pas-vae/seed_0/train``; its ``best.pt``):

- ``r2``: the share of the variance of z_G (the frozen GT encoder's mean latent of G_t) that the
  run's encoder mean z_O of the observation stack explains, 1 - mse / mean per-element variance
  (0: no better than always answering the mean latent);
- the image similarity (occupied + free, lower is better) and the occluded-person recall of
  decode(z_O) against G_t (``pas.eval.metrics``), beside those of the raw O_t and of decode(z_G)
  (the GT-VAE's own reconstruction, the ceiling);
- with ``--fit-epochs N``: the same for a fresh encoder of the first run's architecture fitted to
  z_G alone (Adam 1e-3, batch 64, N epochs), what the encoder can learn from this data without RL.

Driven by ORCA, not by the policy: the frames are the same for every run compared.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from pas.config import load_config  # noqa: E402
from pas.eval.metrics import image_similarity, occluded_person_recall  # noqa: E402
from pas.learn.agent import configure_torch, load_agent  # noqa: E402
from pas.learn.ppo.storage import grid_to_float  # noqa: E402
from pas.learn.pretrain import collect_frames  # noqa: E402
from pas.util import PasError  # noqa: E402

CHUNK = 512


def batched(fn, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return torch.cat([fn(x[i:i + CHUNK]) for i in range(0, len(x), CHUNK)])


def scores(estimate: np.ndarray, gt: np.ndarray, obs: np.ndarray) -> dict:
    sim = image_similarity(estimate, gt)
    rec = occluded_person_recall(estimate, gt, obs)
    return {"is_occupied_free": float(sim["occupied_free"].mean()),
            "is_occupied": float(sim["occupied"].mean()), "is_free": float(sim["free"].mean()),
            "occluded_recall": float(rec["found"].sum() / max(int(rec["occluded"].sum()), 1)),
            "false_occupied_cells": float(rec["false_occupied"].mean())}


def fit_encoder(encoder, grids: torch.Tensor, targets: torch.Tensor, epochs: int,
                seed: int = 0) -> torch.nn.Module:
    """A fresh copy of `encoder` fitted to `targets` (the GT latents) by its mean alone."""
    torch.manual_seed(seed)
    enc = copy.deepcopy(encoder)
    for m in enc.modules():
        if hasattr(m, "reset_parameters"):
            m.reset_parameters()
    opt = torch.optim.Adam(enc.parameters(), 1e-3)
    n, bs = len(grids), 64
    for _ in range(epochs):
        enc.train()
        perm = torch.randperm(n)
        for i in range(0, n - bs + 1, bs):
            idx = perm[i:i + bs]
            loss = ((enc(grid_to_float(grids[idx]))[0] - targets[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return enc.eval()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", action="append", required=True, help="a VAE run folder (repeatable)")
    p.add_argument("--episodes", type=int, default=50, help="test episodes (default 50)")
    p.add_argument("--fit-epochs", type=int, default=0,
                   help="also fit a fresh encoder to z_G for this many epochs (200 episodes)")
    p.add_argument("--out", help="write the results here (JSON)")
    args = p.parse_args(argv)
    configure_torch(1)
    agents = [load_agent(r, "cpu") for r in args.run]
    if any(a.model.gt_vae is None for a in agents):
        raise PasError("every --run must be a VAE method's (it needs the GT-VAE and a decoder)")
    cfg = load_config([str(Path(args.run[0]) / "config.yaml")])
    t0 = time.perf_counter()
    test = collect_frames(cfg, args.episodes, 800_000, {"grid": 4, "gt": 1})
    g, o = test["gt"][:, 0].numpy(), test["grid"][:, -1].numpy()
    ref = agents[0].model
    z_g = batched(lambda x: ref.gt_latent(grid_to_float(x)), test["gt"])
    var = float(z_g.var(0).mean())
    decode = lambda z: batched(ref.decode, z)[:, 0].numpy()  # noqa: E731
    out = {"frames": int(len(g)), "episodes": args.episodes, "z_g_variance": var,
           "o_t": scores(o, g, o), "decode_z_g": scores(decode(z_g), g, o), "runs": {}}
    print(f"{len(g)} test frames; z_G per-element variance {var:.3f}")

    def report(name: str, encoder, model) -> None:
        mu = batched(lambda x: encoder(grid_to_float(x))[0], test["grid"])
        mse = float(((mu - z_g) ** 2).mean())
        est = batched(model.decode, mu)[:, 0].numpy()
        out["runs"][name] = {"mse": mse, "r2": 1.0 - mse / var, **scores(est, g, o)}
        r = out["runs"][name]
        print(f"{name}: r2 {r['r2']:.3f}; decoded IS occ+free {r['is_occupied_free']:.2f} "
              f"(free {r['is_free']:.2f}), recall {r['occluded_recall']:.3f}")

    for run, agent in zip(args.run, agents):
        mine, first = agent.model.gt_vae.state_dict(), ref.gt_vae.state_dict()
        if mine.keys() != first.keys() or not all(torch.equal(mine[k], first[k]) for k in mine):
            raise PasError(f"{run}: another GT-VAE than {args.run[0]}'s (z_G would differ)")
        report(run, agent.model.encoder, agent.model)
    if args.fit_epochs:
        train = collect_frames(cfg, 200, 700_000, {"grid": 4, "gt": 1})
        targets = batched(lambda x: ref.gt_latent(grid_to_float(x)), train["gt"])
        enc = fit_encoder(ref.encoder, train["grid"], targets, args.fit_epochs)
        report(f"fitted to z_G ({args.fit_epochs} epochs, {len(targets)} frames)", enc, ref)
    print(f"O_t: IS occ+free {out['o_t']['is_occupied_free']:.2f} "
          f"(free {out['o_t']['is_free']:.2f}); decode(z_G): "
          f"{out['decode_z_g']['is_occupied_free']:.2f}, recall "
          f"{out['decode_z_g']['occluded_recall']:.3f} ({time.perf_counter() - t0:.0f} s)")
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except PasError as e:
        sys.exit(f"pas_latent: {e}")
