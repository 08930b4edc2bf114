"""What the critic expects just before an episode ends, by how it ends.

    python bench/critic_values.py --checkpoint docs/results/quick_1h/tkl02_s1_ft [--steps 600]

Plays the policy as in training (16 envs, sampled latents and actions, training-like seeds from
5000, autoreset) for `--steps` steps and, for every episode that ends, averages the critic's
value V(s) over its last `--window` steps. Printed per outcome (success, collision, timeout):
the episodes, that mean value, the mean goal distance over the window and the discounted reward
actually collected over it. A critic that foresees collisions gives clearly lower values before
them than before successes. A privileged critic (`model.privileged_critic`) is given the frozen
GT-VAE latent of G_t, as in training.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from pas.learn.agent import load_agent
from pas.sim.envs import INFO_NAMES, CrowdVectorEnv
from pas.learn.ppo.storage import grid_to_float


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, help="run folder or weights file")
    ap.add_argument("--steps", type=int, default=600, help="steps of all 16 envs (default 600)")
    ap.add_argument("--window", type=int, default=20, help="last steps averaged (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="torch seed of the sampling")
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    agent = load_agent(args.checkpoint)
    model, cfg, n = agent.model, agent.config, 16
    gamma = cfg.ppo.gamma
    env = CrowdVectorEnv(n, cfg.env, seed_base=5000, copy=False)
    obs, _ = env.reset()
    hidden = agent.initial_state(n)
    start = np.ones(n, bool)
    live: list[list] = [[] for _ in range(n)]  # (value, goal distance, reward) per step
    ended: dict[str, list] = {k: [] for k in ("timeout", "collision", "success")}
    for _ in range(args.steps):
        with torch.no_grad():
            z_gt = (model.gt_latent(grid_to_float(torch.as_tensor(obs["gt"][:, -1:])))
                    if model.privileged_dim else None)
            out = model.step(agent._grid(obs), agent._state(obs), hidden,
                             torch.as_tensor(start, dtype=torch.float32), privileged=z_gt)
        hidden = out["hidden"]
        goal_dist = np.hypot(obs["state"][:, 0], obs["state"][:, 1])
        value = out["value"].numpy()
        obs, reward, term, trunc, info = env.step(out["action"].numpy().astype(np.float32))
        for i in range(n):
            live[i].append((float(value[i]), float(goal_dist[i]), float(reward[i])))
        start = term | trunc
        for i in np.flatnonzero(start):
            ended[INFO_NAMES[int(info["code"][i])]].append(live[i][-args.window:])
            live[i] = []
    print(f"{args.checkpoint}: {args.steps} steps x {n} envs, last {args.window} steps of each "
          f"episode")
    for name, episodes in ended.items():
        if not episodes:
            print(f"  {name:9s}    0 episodes")
            continue
        v = np.mean([np.mean([s[0] for s in e]) for e in episodes])
        d = np.mean([np.mean([s[1] for s in e]) for e in episodes])
        ret = np.mean([sum(s[2] * gamma ** j for j, s in enumerate(e)) for e in episodes])
        print(f"  {name:9s} {len(episodes):4d} episodes  mean V {v:6.2f}  goal distance "
              f"{d:4.2f} m  discounted reward collected {ret:6.2f}")


if __name__ == "__main__":
    main()
