"""How far a policy that corrects obs-orca (``model.prior: obs-orca``) departs from obs-orca.

    python bench/prior_correction.py --checkpoint RUN_OR_WEIGHTS [--episodes 100] [--out F.json]

Plays the test seeds (``eval.seed_base`` on) with the policy's mean, as ``pas.evaluate`` does,
and at every step compares the action it applies with the one obs-orca would apply in the same
state (obs-orca's action through the same squash: the untrained policy's action exactly). Per
action axis: the mean absolute difference as a fraction of that axis' range (unicycle: max_dv,
max_dtheta; holonomic: the velocity change's disk radius on both) and the share of steps where it
exceeds 0.1 of the range. 0 everywhere is obs-orca itself.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from pas.config import config_to_dict
from pas.eval.episodes import run_episodes, success_summary
from pas.learn.agent import AgentPolicy, load_agent
from pas.sim.envs import CrowdVectorEnv


class _Compared(AgentPolicy):
    """The agent's mean policy, each action compared with obs-orca's in the same state."""

    def __init__(self, agent):
        super().__init__(agent)
        self.diffs: list[np.ndarray] = []
        squash = agent.model.action_squash
        s = agent.config.env.scenario
        if squash is None:
            raise SystemExit("prior_correction: the policy has no squashed actions (model."
                             "action_dist gaussian): its range per axis is not defined")
        self.squash = squash
        self.ranges = (np.array([squash.scale, squash.scale]) if s.kinematics == "holonomic"
                       else np.array([squash.scale, squash.max_dtheta]))

    def act(self, env, obs, episode_start):
        a = super().act(env, obs, episode_start)
        orca = env.orca_actions(False, config_to_dict(self.agent.config.robot_orca))
        state = torch.from_numpy(np.asarray(obs["state"], np.float32))
        with torch.no_grad():
            o = self.squash(self.squash.preimage(torch.from_numpy(orca), state), state).numpy()
        self.diffs.append(np.abs(a - o) / self.ranges)
        return a


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, help="run folder or weights file")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--num-envs", type=int, default=50)
    p.add_argument("--out", type=Path, help="write the figures as JSON there too")
    args = p.parse_args(argv)
    agent = load_agent(args.checkpoint)
    if not agent.config.model.prior:
        print(f"prior_correction: {args.checkpoint} does not correct obs-orca (model.prior is "
              f"empty)", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    policy = _Compared(agent)
    base = agent.config.eval.seed_base
    env = CrowdVectorEnv(min(args.num_envs, args.episodes), agent.config.env, seed_base=base)
    records, _ = run_episodes(env, policy, args.episodes, base)
    d = np.concatenate(policy.diffs)
    out = {"checkpoint": str(args.checkpoint), "episodes": args.episodes, "steps": len(d),
           "mean_abs_diff_of_range": d.mean(0).round(4).tolist(),
           "share_above_0.1_of_range": (d > 0.1).mean(0).round(4).tolist(),
           **{k: v for k, v in success_summary(records).items() if k.endswith("rate")}}
    print(json.dumps(out, indent=1))
    if args.out:
        args.out.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
