"""A look at a scenario before anything is played: the first frame of a few episodes in one PNG.

Usage::

    python -m pas.scenario --config configs/corner.yaml --out corner.png
    python -m pas.scenario --config configs/corridor.yaml --seeds 1000,1001,1002,1003 --out c.png
    python -m pas.scenario --set env.scenario.obstacles='[[[1,-1],[2,-1],[2,1],[1,1]]]' --out p.png

Each panel is one seed's episode at its start: the walls (grey), the robot (yellow) and its goal
(star), the robot's route through the layout's waypoint (dotted), every human with a dashed line
to its goal, and the laser's 3 m field of view; with ``--grids`` the first seed's O_t and G_t
beside it. The config is checked as every command checks it: a malformed scenario (a polygon
that is clockwise or crosses itself, a start or goal inside a wall, a goal the start cannot
reach) stops here with the message that names it. See docs/walls.md.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from pas.config import load_config
from pas.eval.render import ROBOT_COLOR, draw_walls
from pas.util import PasError, atomic_write_bytes

__all__ = ["scenario_states", "draw_scenario", "main"]


def scenario_states(cfg, seeds: Sequence[int]) -> list[dict]:
    """The first state (``env_state``) and grids of each seed's episode."""
    from pas.sim.envs import CrowdVectorEnv
    env = CrowdVectorEnv(1, cfg.env, seed_base=int(seeds[0]), num_threads=1, copy=True)
    try:
        out = []
        for seed in seeds:
            env.core.reset_env(0, int(seed))
            state = env.env_state(0)
            state["obs"] = env.buffers["obs"][0, -1].copy()
            state["gt"] = env.buffers["gt"][0, -1].copy()
            out.append(state)
        return out
    finally:
        env.close()


def _panel(ax, state: dict, fov: float) -> None:
    from matplotlib.patches import Circle
    draw_walls(ax, [np.asarray(w) for w in state["walls"]])
    robot, goal = np.asarray(state["robot_position"]), np.asarray(state["goal"])
    route = [robot, *np.asarray(state["waypoints"]).reshape(-1, 2), goal]
    ax.plot(*np.stack(route).T, ls=":", color="k", lw=1.0, zorder=2)
    for wp in np.asarray(state["waypoints"]).reshape(-1, 2):
        ax.plot(*wp, marker="x", color="k", ms=7, zorder=3)
    for (x, y, _, _, r), g in zip(np.asarray(state["humans"]), np.asarray(state["human_goals"])):
        ax.add_patch(Circle((x, y), r, fill=False, ec="tab:blue", lw=1.4, zorder=4))
        ax.plot([x, g[0]], [y, g[1]], ls="--", color="tab:blue", lw=0.6, alpha=0.6, zorder=2)
    ax.add_patch(Circle(robot, float(state["robot_radius"]), fc=ROBOT_COLOR, ec="k", zorder=5))
    ax.add_patch(Circle(robot, fov, fill=False, ec="tab:green", ls="--", lw=0.7, zorder=1))
    ax.plot(*goal, marker="*", ms=13, color="tab:red", mec="k", zorder=6)
    pts = np.concatenate([np.stack(route)] + [np.asarray(w) for w in state["walls"]])
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    ax.set_title(f"{state['layout']}, seed {state['seed']}", fontsize=8)


def draw_scenario(cfg, states: list[dict], grids: bool = False, dpi: int = 110) -> bytes:
    """The PNG of `states` (scenario_states), one panel each, and O_t / G_t of the first."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pas.eval.render import _CODE_RGB
    cols = len(states) + (2 if grids else 0)
    fig, axes = plt.subplots(1, cols, figsize=(3.0 * cols, 3.2), dpi=dpi, squeeze=False)
    for ax, state in zip(axes[0], states):
        _panel(ax, state, cfg.env.grid.fov_radius)
    if grids:
        half = cfg.env.grid.size * cfg.env.grid.resolution / 2
        for ax, key, name in zip(axes[0][len(states):], ("obs", "gt"), ("O_t", "G_t")):
            ax.imshow(_CODE_RGB[states[0][key]], origin="lower", extent=(-half, half, -half, half),
                      interpolation="nearest")
            ax.set_title(f"{name} of seed {states[0]['seed']}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 1000,1001, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(seeds) > 12:
        raise argparse.ArgumentTypeError(f"expected 1 to 12 seeds >= 0, got {text!r}")
    return seeds


def main(argv: Sequence[str] | None = None) -> int:
    from pas.cli import positive_int
    from pas.eval.evaluate import check_writable
    p = argparse.ArgumentParser(prog="python -m pas.scenario", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", metavar="F", action="append", default=[],
                   help="YAML file of overrides (repeatable)")
    p.add_argument("--set", metavar="K=V", action="append", default=[], dest="overrides",
                   help="override one value")
    p.add_argument("--seeds", type=_seeds, default=[1000, 1001, 1002, 1003],
                   help="episode seeds, one panel each (default 1000,1001,1002,1003)")
    p.add_argument("--grids", action="store_true", help="also O_t and G_t of the first seed")
    p.add_argument("--dpi", type=positive_int, default=110, help="resolution (default 110)")
    p.add_argument("--out", required=True, metavar="FILE.png", help="the picture")
    args = p.parse_args(list(sys.argv[1:] if argv is None else argv))
    out = Path(args.out)
    check_writable(out)
    try:
        cfg = load_config(args.config, args.overrides)
        states = scenario_states(cfg, args.seeds)
    except FileNotFoundError as e:
        raise PasError(str(e)) from None
    atomic_write_bytes(out, draw_scenario(cfg, states, args.grids, args.dpi))
    s = cfg.env.scenario
    drawn = ", ".join(str(st["layout"]) for st in states)  # each seed's, of a mix too
    print(f"layout {s.layout_text()}: {len(states[0]['walls'])} walls, {len(s.obstacles)} of them "
          f"given, {s.num_humans} humans; seeds {', '.join(map(str, args.seeds))} ({drawn}) -> "
          f"{out}")
    return 0
