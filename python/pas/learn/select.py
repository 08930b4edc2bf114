"""Pick a run's policy on more validation episodes than training could afford.

    python -m pas.select --run runs/quick                  # 400 episodes, seeds 100..499
    python -m pas.select --run runs/quick --episodes 200 --threads 1

During training ``best.pt`` is the best of many validations on the same 100 seeds. Each of them
is noisy (one standard error is about 4 points at 80% success), so the maximum favours a lucky
checkpoint. This command plays every candidate of a run folder on ``--episodes`` further seeds
(deterministic actions and mean latents, as in validation and evaluation) and installs the
winner as ``best.pt``, the file that ``--checkpoint DIR`` uses. The candidates are ``best.pt``,
``latest.pt`` (the end of the schedule), ``best_val.pt`` and ``top/*.pt`` (kept with
``train.keep_top``); one per training step.

The seeds must be disjoint from the test seeds (``eval.seed_base`` .. + ``eval.episodes``):
that is checked. The default range, 100..499, also leaves out the 100 validation seeds, so
the new score does not share the noise that picked the checkpoints. Training episodes use seeds
from ``train.train_seed_base`` (2000 by default) upwards.

Writes ``selection.json`` (every candidate's scores, the winner, the seeds, the command). When
the winner is not the current ``best.pt``, that file is first kept as ``best_val.pt`` (once: a
later selection does not overwrite it), so nothing is lost and the selection can be rerun.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import torch

from pas.config import load_config
from pas.learn.agent import (Agent, configure_torch, largest_divisor, resolve_device,
                             validation_scores)
from pas.learn.checkpoints import load_checkpoint, save_checkpoint
from pas.learn.models import build_model
from pas.sim.envs import CrowdVectorEnv
from pas.util import PasError, atomic_write_bytes

__all__ = ["candidates", "select", "main"]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m pas.select", description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="run folder of python -m pas.train")
    p.add_argument("--episodes", type=int, default=400, help="episodes per candidate (400)")
    p.add_argument("--seed-base", type=int, default=100, help="first seed (100)")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="cpu")
    p.add_argument("--dry-run", action="store_true",
                   help="score and write selection.json, but leave best.pt as it is")
    return p.parse_args(argv)


def _load(path: Path) -> dict:
    ckpt = load_checkpoint(path)
    if "global_step" not in ckpt:
        raise PasError(f"{path}: not a pas.train checkpoint")
    return ckpt


def candidates(run: Path) -> list[tuple[Path, dict]]:
    """One checkpoint per training step, in step order; best.pt wins a duplicate (it holds the
    validation numbers), then best_val.pt, top/ and latest.pt."""
    files = [run / "best.pt", run / "best_val.pt", *sorted((run / "top").glob("step_*.pt")),
             run / "latest.pt"]
    seen: dict[int, tuple[Path, dict]] = {}
    for f in files:
        if f.is_file():
            ckpt = _load(f)
            seen.setdefault(int(ckpt["global_step"]), (f, ckpt))
    return [seen[k] for k in sorted(seen)]


def select(run: Path, episodes: int, seed_base: int, device: str = "cpu",
           dry_run: bool = False, progress: bool = True) -> dict:
    """Scores every candidate of `run` on `episodes` seeds from `seed_base`, writes
    ``selection.json`` and (unless `dry_run`) installs the winner as ``best.pt``."""
    if not (run / "config.yaml").is_file():
        raise PasError(f"{run}: no config.yaml (not a pas.train run folder)")
    cfg = load_config([run / "config.yaml"])
    if episodes < 1 or seed_base < 0:
        raise PasError("--episodes must be >= 1 and --seed-base >= 0")
    test = range(cfg.eval.seed_base, cfg.eval.seed_base + cfg.eval.episodes)
    if seed_base < test.stop and test.start < seed_base + episodes:
        raise PasError(f"seeds {seed_base}..{seed_base + episodes - 1} overlap the test seeds "
                       f"{test.start}..{test.stop - 1}: choose others")
    found = candidates(run)
    if not found:
        raise PasError(f"{run}: no checkpoint (best.pt, latest.pt or top/)")
    model = build_model(cfg)
    agent = Agent(cfg, model, resolve_device(device))  # moves the model, acts in eval mode
    env = CrowdVectorEnv(largest_divisor(episodes, cfg.eval.num_envs), cfg.env,
                         seed_base=seed_base, copy=True)

    from tqdm import tqdm

    rows = []
    for path, ckpt in tqdm(found, desc="pas.select", unit="checkpoint", disable=not progress):
        model.load_state_dict(ckpt["model"])
        score = validation_scores(agent, env, episodes, seed_base)
        val = ckpt.get("val") or {}
        rows.append({"file": str(path.relative_to(run)), "global_step": int(ckpt["global_step"]),
                     "update": int(ckpt.get("update", -1)),
                     "val_success_rate": val.get("success_rate"), **score})
    # ties: the higher training-time validation, then the later step
    best = max(range(len(rows)), key=lambda i: (rows[i]["success_rate"],
                                                rows[i]["val_success_rate"] or -1.0,
                                                rows[i]["global_step"]))
    winner_path, winner = found[best]
    result = {"run": str(run), "episodes": episodes, "seeds": [seed_base, seed_base + episodes - 1],
              "candidates": rows, "winner": rows[best], "installed": False,
              "command": "python -m pas.select " + shlex.join(sys.argv[1:])}
    current = run / "best.pt"
    if not dry_run and winner_path != current:
        if current.is_file() and not (run / "best_val.pt").exists():
            current.replace(run / "best_val.pt")
        payload = {k: winner[k] for k in ("model", "update", "global_step") if k in winner}
        payload["val"] = winner.get("val") or {}
        payload["selected"] = {k: v for k, v in rows[best].items() if k != "file"} | {
            "from": rows[best]["file"], "seeds": result["seeds"]}
        save_checkpoint(current, payload)
    result["installed"] = not dry_run  # a winner that already is best.pt needs no copy
    atomic_write_bytes(run / "selection.json", (json.dumps(result, indent=2) + "\n").encode())
    return result


def main(argv=None) -> int:
    args = parse_args(argv)
    configure_torch(args.threads)
    t0 = time.perf_counter()
    result = select(Path(args.run), args.episodes, args.seed_base, args.device, args.dry_run)
    for r in result["candidates"]:
        val = r["val_success_rate"]
        print(f"{r['file']:>24}  step {r['global_step']:>9}  validation "
              f"{'-' if val is None else f'{val:.2f}'}  selection {r['success_rate']:.3f} "
              f"(collision {r['collision_rate']:.3f}, timeout {r['timeout_rate']:.3f})")
    w = result["winner"]
    verb = "installed as best.pt" if result["installed"] else "not installed (--dry-run)"
    print(f"pas.select: {w['file']} (step {w['global_step']}) wins with {w['success_rate']:.3f} "
          f"on seeds {result['seeds'][0]}..{result['seeds'][1]}: {verb} "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0
