"""``python -m pas.collisions``: how a policy's collisions happen, beside a baseline's outcome.

    python -m pas.collisions --checkpoint docs/results/pas_vae_turtlebot --baseline obs-orca \\
        --config configs/turtlebot.yaml --episodes 500 --out docs/results/turtlebot_collisions

Plays the test seeds one episode at a time (``pas.render``'s recorder: every frame's robot pose
and velocity, every person and whether the robot saw them) with the policy and with the baseline
method, and classifies each of the policy's collisions by the frame before the contact (t = T-1):

- ``bearing``: where the person was relative to the robot's heading (unicycle) or direction of
  travel (holonomic; its goal direction when at rest): front (within 45 deg), side, rear (beyond
  135 deg);
- ``approach``: the person's walking direction against the robot's heading: head-on (beyond 135
  deg), crossing, same way (within 45 deg), standing (below 0.05 m/s);
- ``closer``: who closed the gap in the last step: the robot (its speed along the line to the
  person is larger than the person's towards it), the person, or both (within 20% of each other);
- ``seen``: whether the person was detected in O_t at t = T-1, in the last second only, not in
  the last second but earlier, or never in the episode;
- ``robot``: what the robot was doing: reversing (speed along its heading below -0.02 m/s),
  stopped (below 0.05 m/s), turning (its last heading change over half the turn limit,
  unicycle), or driving;
- ``baseline``: how the baseline's episode of the same seed ended.

It also counts how often the policy's own actions reach the robot's limits (where the env clips
them), over all steps and in the last second before the collisions, and scores both robots'
episodes by the objective the policy was trained on: the mean discounted return
sum_t gamma^t r_t from the start (gamma = the policy's ``ppo.gamma``) and the undiscounted return.
Where the baseline succeeds far more often but its discounted return is not higher, the training
objective does not prefer the safer robot, and more training will not find it.

Writes OUT/collisions.csv (one row per collision), OUT/summary.json and OUT/summary.md (counts and
shares per category), and the trajectories of up to ``--render`` episodes where the baseline
succeeded and the policy collided (OUT/render/seedS.png, the policy's on the left), so that one
can look instead of read.
"""

from __future__ import annotations

import argparse
import collections
import csv
import io
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from pas.cli import positive_int
from pas.config import load_config
from pas.eval.evaluate import (check_checkpoint, check_writable_dir, load_checkpoint_agent,
                               make_policy)
from pas.eval.render import record_episode, render_trajectory, tile
from pas.util import atomic_write_bytes

FIELDS = ("seed", "steps", "bearing", "approach", "closer", "seen", "robot", "baseline",
          "bearing_deg", "approach_deg", "robot_speed", "person_speed", "robot_closing",
          "person_closing", "first_seen_step")
CATEGORIES = ("bearing", "approach", "closer", "seen", "robot", "baseline")


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Unsigned angle between 2D vectors [deg] (0 when either is zero)."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        return 0.0
    return math.degrees(math.acos(float(np.clip(np.dot(a, b) / (na * nb), -1.0, 1.0))))


def classify(rec, unicycle: bool, max_dtheta: float) -> dict:
    """The categories of the collision that ends ``rec`` (see the module docstring)."""
    t = rec.steps - 1                                    # the frame before the contact
    p, v = rec.robot[t], rec.robot_vel[t]
    humans = rec.humans[rec.steps]                       # the contact frame: who is touching
    gaps = np.linalg.norm(humans[:, :2] - rec.robot[rec.steps], axis=1) - humans[:, 4] \
        - rec.robot_radius
    k = int(np.argmin(gaps))
    q, u = rec.humans[t][k, :2], rec.humans[t][k, 2:4]
    heading = np.array([math.cos(rec.heading[t]), math.sin(rec.heading[t])]) if unicycle else (
        v if np.linalg.norm(v) > 0.05 else rec.goal - p)
    to_person = q - p
    n = to_person / max(np.linalg.norm(to_person), 1e-9)
    bearing = _angle(heading, to_person)
    approach = _angle(heading, u)
    robot_closing, person_closing = float(np.dot(v, n)), float(-np.dot(u, n))
    seen_steps = [i for i, st in enumerate(rec.status[:t + 1]) if st[k] == 0]
    status = rec.status[t][k]
    forward = float(np.dot(v, heading) / max(np.linalg.norm(heading), 1e-9))
    # the last action: the heading change from t to the contact frame
    turning = unicycle and abs(_wrap(rec.heading[rec.steps] - rec.heading[t])) > 0.5 * max_dtheta
    return {
        "bearing": "front" if bearing <= 45 else "side" if bearing <= 135 else "rear",
        "approach": ("standing" if np.linalg.norm(u) < 0.05 else "head-on" if approach > 135
                     else "crossing" if approach > 45 else "same way"),
        "closer": ("both" if abs(robot_closing - person_closing) <= 0.2 * max(
            abs(robot_closing), abs(person_closing), 1e-9) else
                   "robot" if robot_closing > person_closing else "person"),
        "seen": ("now" if status == 0 else "within 1 s" if status == 1 else
                 "earlier" if seen_steps else "never"),
        "robot": ("reversing" if forward < -0.02 else "stopped" if np.linalg.norm(v) < 0.05
                  else "turning" if turning else "driving"),
        "bearing_deg": round(bearing, 1), "approach_deg": round(approach, 1),
        "robot_speed": round(float(np.linalg.norm(v)), 3),
        "person_speed": round(float(np.linalg.norm(u)), 3),
        "robot_closing": round(robot_closing, 3), "person_closing": round(person_closing, 3),
        "first_seen_step": seen_steps[0] if seen_steps else -1,
    }


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def discounted_return(rewards, gamma: float) -> float:
    """sum_t gamma^t r_t over one episode's rewards."""
    r = np.asarray(rewards, np.float64)
    return float(np.sum(r * gamma ** np.arange(len(r))))


class Objective:
    """The training objective's score of two robots' episodes on the same seeds: the mean and
    standard error of the discounted return (gamma) and of the return, overall and per outcome."""

    def __init__(self, gamma: float):
        self.gamma = float(gamma)
        self.rows = {"policy": [], "baseline": []}

    def add(self, who: str, rec) -> None:
        self.rows[who].append((rec.outcome, discounted_return(rec.rewards, self.gamma),
                               float(np.sum(rec.rewards))))

    def summary(self) -> dict:
        def stats(x):
            x = np.asarray(x, np.float64)
            se = float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else 0.0
            return {"mean": round(float(x.mean()), 3), "se": round(se, 3), "n": int(len(x))}

        out = {"gamma": self.gamma}
        for who, rows in self.rows.items():
            if not rows:
                continue
            entry = {"discounted": stats([d for _, d, _ in rows]),
                     "return": stats([r for _, _, r in rows]), "by_outcome": {}}
            for o in sorted({o for o, _, _ in rows}):
                entry["by_outcome"][o] = stats([d for oo, d, _ in rows if oo == o])
            out[who] = entry
        return out


class LimitShare:
    """How often the policy's actions reach the robot's limits (unicycle: |dv| >= max_dv,
    |dtheta| >= max_dtheta, each axis; holonomic: a velocity change of at least max_dv), over
    every step and over the last second (4 steps) before each collision."""

    def __init__(self, cfg):
        s = cfg.env.scenario
        self.unicycle = s.kinematics == "unicycle"
        self.limits = np.array([s.unicycle_max_dv, s.unicycle_max_dtheta]) if self.unicycle \
            else np.array([s.robot_max_accel * s.time_step])
        self.all, self.before = [], []

    def at_limit(self, rec) -> np.ndarray:
        a = np.asarray(rec.actions, np.float64).reshape(-1, 2)
        if self.unicycle:
            return np.abs(a) >= self.limits * (1 - 1e-6)
        dv = np.linalg.norm(a - np.asarray(rec.robot_vel[:len(a)]), axis=1, keepdims=True)
        return dv >= self.limits * (1 - 1e-6)

    def add(self, rec) -> None:
        hit = self.at_limit(rec)
        self.all.append(hit)
        if rec.outcome == "collision":
            self.before.append(hit[-4:])

    def summary(self) -> dict:
        names = ["dv", "dtheta"] if self.unicycle else ["velocity change"]
        out = {}
        for key, parts in (("all steps", self.all), ("last 1 s before a collision", self.before)):
            if parts:
                share = np.concatenate(parts).mean(axis=0)
                out[key] = {n: round(float(v), 3) for n, v in zip(names, share)}
        return out


def summarize(rows: list[dict], episodes: int, policy_outcomes: dict, baseline_outcomes: dict,
              limits: dict | None = None, objective: dict | None = None) -> dict:
    """Counts per category, and the outcomes of both policies on the seeds played."""
    counts = {c: dict(collections.Counter(r[c] for r in rows).most_common()) for c in CATEGORIES}
    both = collections.Counter((policy_outcomes[s], baseline_outcomes[s]) for s in policy_outcomes)
    return {"episodes": episodes, "collisions": len(rows), "counts": counts,
            "actions_at_limits": limits or {},
            "outcomes": {"policy": dict(collections.Counter(policy_outcomes.values())),
                         "baseline": dict(collections.Counter(baseline_outcomes.values()))},
            "policy_vs_baseline": {f"{a} / {b}": n for (a, b), n in sorted(both.items())},
            "objective": objective or {}}


def summary_markdown(summary: dict, policy: str, baseline: str) -> str:
    n = max(summary["collisions"], 1)
    lines = [f"# Collisions of {policy} ({summary['collisions']} of {summary['episodes']} "
             f"episodes), beside {baseline}", ""]
    for c in CATEGORIES:
        lines += [f"| {c} | collisions | share |", "|---|---:|---:|"]
        lines += [f"| {k} | {v} | {100 * v / n:.0f}% |" for k, v in summary["counts"][c].items()]
        lines.append("")
    lines += [f"| {policy} / {baseline} | episodes |", "|---|---:|"]
    lines += [f"| {k} | {v} |" for k, v in summary["policy_vs_baseline"].items()]
    if summary["actions_at_limits"]:
        axes = list(next(iter(summary["actions_at_limits"].values())))
        lines += ["", "| the policy's actions at the robot's limits | " + " | ".join(axes) + " |",
                  "|---|" + "---:|" * len(axes)]
        lines += [f"| {k} | " + " | ".join(f"{100 * v[a]:.0f}%" for a in axes) + " |"
                  for k, v in summary["actions_at_limits"].items()]
    lines += _objective_markdown(summary.get("objective") or {}, policy, baseline)
    return "\n".join(lines) + "\n"


def _objective_markdown(obj: dict, policy: str, baseline: str) -> list[str]:
    if "policy" not in obj:
        return []
    outcomes = sorted(set(obj["policy"]["by_outcome"]) | set(obj.get("baseline", {}).get(
        "by_outcome", {})))
    lines = ["", f"| the training objective (gamma {obj['gamma']}) | discounted return | return | "
             + " | ".join(f"discounted, {o}" for o in outcomes) + " |",
             "|---|---:|---:|" + "---:|" * len(outcomes)]
    for who, name in (("policy", policy), ("baseline", baseline)):
        e = obj.get(who)
        if not e:
            continue
        cells = [f"{e['discounted']['mean']:.2f} ± {e['discounted']['se']:.2f}",
                 f"{e['return']['mean']:.2f} ± {e['return']['se']:.2f}"]
        for o in outcomes:
            b = e["by_outcome"].get(o)
            cells.append(f"{b['mean']:.2f} (n {b['n']})" if b else "")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m pas.collisions", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, metavar="DIR|FILE.pt", help="the policy")
    p.add_argument("--baseline", default="obs-orca", choices=("obs-orca", "gt-orca"),
                   help="the model-based robot on the same seeds (default obs-orca)")
    p.add_argument("--config", action="append", default=[],
                   help="YAML overrides for the baseline's env and robot (e.g. "
                        "configs/turtlebot.yaml); the policy keeps its own")
    p.add_argument("--episodes", type=positive_int, default=500, help="test seeds (500)")
    p.add_argument("--seed-base", type=int, default=1000, help="first seed (1000)")
    p.add_argument("--render", type=int, default=6,
                   help="trajectories drawn of episodes where the baseline succeeds and the "
                        "policy collides (6)")
    p.add_argument("--out", required=True, help="folder for collisions.csv, summary.*, render/")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    out = Path(args.out)
    check_writable_dir(out)
    check_checkpoint(args.checkpoint)
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    agent = load_checkpoint_agent(args.checkpoint, "cpu")
    cfg = agent.config
    base_cfg = load_config(args.config, [f"method={args.baseline}"])
    s = cfg.env.scenario
    unicycle = s.kinematics == "unicycle"
    seeds = range(args.seed_base, args.seed_base + args.episodes)
    rows, kept, pol, bas = [], {}, {}, {}
    limits = LimitShare(cfg)
    objective = Objective(cfg.ppo.gamma)
    for seed in tqdm(seeds, desc="pas.collisions", unit="ep", file=sys.stderr):
        rec = record_episode(cfg, make_policy(cfg.method, cfg, agent), seed)
        b = record_episode(base_cfg, make_policy(args.baseline, base_cfg), seed)
        pol[seed], bas[seed] = rec.outcome, b.outcome
        limits.add(rec)
        objective.add("policy", rec)
        objective.add("baseline", b)
        if rec.outcome != "collision":
            continue
        rows.append({"seed": seed, "steps": rec.steps, "baseline": b.outcome,
                     **classify(rec, unicycle, s.unicycle_max_dtheta)})
        if b.outcome == "success" and len(kept) < args.render:
            kept[seed] = (rec, b)
    summary = summarize(rows, args.episodes, pol, bas, limits.summary(), objective.summary())
    summary.update(policy=str(args.checkpoint), baseline=args.baseline,
                   seeds=[args.seed_base, args.seed_base + args.episodes - 1],
                   command="python -m pas.collisions " + " ".join(sys.argv[1:] if argv is None
                                                                  else argv))
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS)
    w.writeheader()
    w.writerows({k: r[k] for k in FIELDS} for r in rows)
    atomic_write_bytes(out / "collisions.csv", buf.getvalue().encode())
    atomic_write_bytes(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    md = summary_markdown(summary, Path(args.checkpoint).name, args.baseline)
    atomic_write_bytes(out / "summary.md", md.encode())
    _render(kept, out / "render", args.baseline)
    print(md)
    print(f"-> {out}/collisions.csv, summary.json, summary.md, render/ ({len(kept)} episodes)")
    return 0


def _render(kept: dict, folder: Path, baseline: str) -> None:
    """Side-by-side trajectories (policy | baseline) of the kept seeds."""
    if not kept:
        return
    import imageio.v2 as imageio

    folder.mkdir(parents=True, exist_ok=True)
    for seed, (rec, b) in kept.items():
        pair = []
        for name, r in (("policy", rec), (baseline, b)):
            png = folder / f".seed{seed}_{name}.png"
            render_trajectory(r, png)
            pair.append(imageio.imread(png))
            png.unlink()
        imageio.imwrite(folder / f"seed{seed}.png", tile(pair, axis=1))  # each has its title
