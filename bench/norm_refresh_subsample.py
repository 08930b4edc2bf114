"""How far BatchNorm statistics from every k-th rollout step are from those of the whole rollout.

    python bench/norm_refresh_subsample.py --checkpoint docs/results/pas_vae [--stride 4]

Plays one training-size rollout (16 envs x 32 steps, sampled actions) with the policy, then runs
its encoder over all frames and over every `stride`-th step, and prints, for each BatchNorm
layer, the largest per-channel gap of the batch means (in standard deviations of the full
rollout) and of the batch variances (relative). This is the error of one refresh with
`ppo.norm_refresh_stride`; the running statistics average ~10 refreshes (momentum 0.1) on top.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from pas.learn.agent import load_agent
from pas.sim.envs import CrowdVectorEnv
from pas.learn.ppo.storage import grid_to_float


def batch_stats(encoder: torch.nn.Module, grids: torch.Tensor) -> list:
    """(mean, var) per channel of the input of each BatchNorm layer for one batch."""
    found = []
    hooks = [m.register_forward_hook(
        lambda mod, inp, out: found.append((inp[0].mean((0, 2, 3)), inp[0].var((0, 2, 3)))))
        for m in encoder.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    try:
        with torch.no_grad():
            encoder(grids)
    finally:
        for h in hooks:
            h.remove()
    return found


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True, metavar="DIR")
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=32)
    ap.add_argument("--seed", type=int, default=5000)
    args = ap.parse_args(argv)
    if args.stride < 1 or args.num_envs < 1 or args.steps < args.stride:
        ap.error("need --stride >= 1, --num-envs >= 1 and --steps >= --stride")
    torch.set_num_threads(1)
    agent = load_agent(args.checkpoint)
    env = CrowdVectorEnv(args.num_envs, agent.config.env, seed_base=args.seed, copy=True)
    obs, _ = env.reset(seed=args.seed)
    hidden, start = agent.initial_state(args.num_envs), np.ones(args.num_envs, bool)
    frames = []
    for _ in range(args.steps):
        frames.append(obs[agent.input_key][:, -agent.in_channels:].copy())
        action, hidden = agent.act(obs, hidden, start, deterministic=False)
        obs, _, term, trunc, _ = env.step(action)
        start = term | trunc
    grids = grid_to_float(torch.as_tensor(np.stack(frames)))
    enc = agent.model.encoder.eval()
    full = batch_stats(enc, grids.reshape(-1, *grids.shape[2:]))
    sub = batch_stats(enc, grids[::args.stride].reshape(-1, *grids.shape[2:]))
    n_full, n_sub = grids.shape[0] * grids.shape[1], grids[::args.stride].shape[0] * grids.shape[1]
    print(f"{n_sub} of {n_full} frames (every {args.stride}th step)")
    print("layer  max |mean gap| / sd   max |var gap| / var")
    for i, ((mf, vf), (ms, vs)) in enumerate(zip(full, sub)):
        print(f"{i:5d}  {float(((ms - mf).abs() / vf.sqrt()).max()):18.4f}  "
              f"{float(((vs - vf).abs() / vf).max()):19.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
