"""Pictures of one episode: an animation (GIF and MP4) and a trajectory plot.

Usage::

    python -m pas.render --method obs-orca --seed 1000 --out docs/results/episode_obs_orca
    python -m pas.render --checkpoint runs/pas_vae --seed 1003 --out runs/pas_vae/render

Writes into ``--out``:

- ``seed<S>.gif`` and ``seed<S>.mp4``: one frame per step (real time at the default 4 fps). Left,
  the world view: the robot (yellow disk, velocity arrow), its goal (star), the humans coloured
  blue when detected in the current observation, magenta when seen within the last 1 s (4 steps),
  red when occluded (not seen for longer, or never), with their last positions fading behind
  them; the laser field of view (the 3 m circle) and the laser returns; walls (static
  obstacles, docs/walls.md) as grey polygons, the ones the laser hits in this frame darker.
  Beside it the current observation grid O_t and ground-truth grid G_t of the frame
  (robot-centred, world-axis-aligned; white free, grey unknown, black occupied) and, for VAE
  checkpoints, the decoded PaS estimate.
- ``seed<S>_trajectory.png``: the whole episode like the paper's figures: paths of the robot and
  every human, their disks every ``--traj-every`` steps fading from old to new, disk edges
  coloured by visibility at that time.
- ``seed<S>.json``: outcome, steps, the command and the config hash.
- with ``--frames auto`` (or a list of steps): ``seed<S>_frames.png``, those animation frames
  stacked, e.g. the frames with the most occluded humans inside the grid window.

Several policies on the same seed (``--checkpoint`` / ``--method`` repeated, ``--label`` to name
them): each goes into ``OUT/<label>/`` and ``OUT/seed<S>_trajectories.png`` puts their trajectory
plots side by side::

    python -m pas.render --checkpoint runs/seq_gt_vae --checkpoint runs/obs_fe \
        --checkpoint runs/pas_vae --seed 1003 --out runs/compare

The env resets itself when an episode ends, so the last frame's humans are their positions one
step earlier advanced by their velocity (the robot and both grids are exact); the frame says so.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from pas.config import ConfigError, config_hash, load_config
from pas.util import atomic_replace, atomic_write_bytes

__all__ = ["EpisodeRecord", "record_episode", "render_animation", "render_trajectory", "main"]

ROBOT_COLOR = "#FFD300"
SEEN_COLOR = "tab:blue"
RECENT_COLOR = "magenta"
OCCLUDED_COLOR = "tab:red"
RECENT_STEPS = 4  # "seen within the last 1 s" at dt = 0.25 s


@dataclass
class EpisodeRecord:
    """Everything drawn, per frame t = 0 .. T (T = steps; frame T is the state after the end)."""

    seed: int
    method: str
    time_step: float
    robot_radius: float
    fov_radius: float
    grid_extent: float                      # half width of the grids [m]
    goal: np.ndarray                        # (2,)
    robot: list = field(default_factory=list)      # (2,) positions
    robot_vel: list = field(default_factory=list)  # (2,)
    heading: list = field(default_factory=list)    # [rad]
    humans: list = field(default_factory=list)     # (H, 5): x, y, vx, vy, r
    status: list = field(default_factory=list)     # (H,) int: 0 seen now, 1 within 1 s, 2 occluded
    returns: list = field(default_factory=list)    # (K, 2) laser return points (world)
    obs: list = field(default_factory=list)        # (G, G) uint8 codes of O_t
    gt: list = field(default_factory=list)         # (G, G) uint8 codes of G_t
    decoded: list = field(default_factory=list)    # (G, G) float estimates (VAE checkpoints)
    actions: list = field(default_factory=list)    # (2,) the policy's action at t = 0 .. T-1,
                                                   # before the env's limits
    rewards: list = field(default_factory=list)    # the reward of each step t = 0 .. T-1
    walls: list = field(default_factory=list)      # (K, 2) vertices of each static obstacle
    walls_seen: list = field(default_factory=list)  # (W,) per frame: the laser hits the wall
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (P, 2) route
    outcome: str = ""

    @property
    def steps(self) -> int:
        return len(self.robot) - 1


def _visibility(state: dict) -> np.ndarray:
    detected = np.asarray(state["detected"]).astype(bool)
    last = np.asarray(state["last_seen_step"])
    recent = (last >= 0) & (last >= int(state["step"]) - RECENT_STEPS)
    return np.where(detected, 0, np.where(recent, 1, 2))


def _returns(state: dict, angle_min: float, increment: float, range_max: float) -> np.ndarray:
    r = np.asarray(state["scan"], np.float64)
    ang = float(state["robot_heading"]) + angle_min + increment * np.arange(r.size)
    ok = np.isfinite(r) & (r < range_max)
    p = np.asarray(state["robot_position"], np.float64)
    return np.stack([p[0] + r[ok] * np.cos(ang[ok]), p[1] + r[ok] * np.sin(ang[ok])], axis=1)


def record_episode(cfg, policy, seed: int) -> EpisodeRecord:
    """Plays test seed ``seed`` with ``policy`` (see ``pas.evaluate``) and records every frame."""
    from pas import _core
    from pas.config import config_to_dict
    from pas.sim.envs import INFO_NAMES, CrowdVectorEnv

    # Next-step autoreset: the step that ends the episode leaves the env in its final state.
    from gymnasium.vector import AutoresetMode
    env = CrowdVectorEnv(1, cfg.env, seed_base=int(seed), num_threads=1, copy=True,
                         autoreset_mode=AutoresetMode.NEXT_STEP)
    laser = _core.Laser(config_to_dict(cfg.env.laser))
    angle_min, inc = laser.angle_min, laser.angle_increment
    g = cfg.env.grid
    obs, _ = env.reset()
    policy.reset(1)
    s0 = env.env_state(0)
    rec = EpisodeRecord(seed=int(seed), method=cfg.method, time_step=cfg.env.scenario.time_step,
                        robot_radius=float(s0["robot_radius"]), fov_radius=g.fov_radius,
                        grid_extent=g.size * g.resolution / 2, goal=np.asarray(s0["goal"]),
                        walls=[np.asarray(w, np.float64) for w in s0["walls"]],
                        waypoints=np.asarray(s0["waypoints"], np.float64).reshape(-1, 2))

    def add(state, o, decoded):
        rec.robot.append(np.asarray(state["robot_position"], np.float64))
        rec.robot_vel.append(np.asarray(state["robot_velocity"], np.float64))
        rec.heading.append(float(state["robot_heading"]))
        rec.humans.append(np.asarray(state["humans"], np.float64).copy())
        rec.status.append(_visibility(state))
        rec.returns.append(_returns(state, angle_min, inc, cfg.env.laser.range_max))
        rec.walls_seen.append(np.asarray(state["walls_seen"], bool).copy())
        rec.obs.append(o["grid"][0, -1].copy())
        rec.gt.append(o["gt"][0, -1].copy())
        if decoded is not None:
            rec.decoded.append(np.asarray(decoded[0], np.float32))

    start = np.ones(1, bool)
    try:
        while True:
            state = env.env_state(0)
            add(state, obs, policy.decode(obs))
            actions = policy.act(env, obs, start)
            rec.actions.append(np.array(actions[0], np.float64))
            obs, reward, term, trunc, info = env.step(actions)
            rec.rewards.append(float(reward[0]))
            start[:] = False
            if term[0] or trunc[0]:
                break
        rec.outcome = INFO_NAMES.get(int(info["code"][0]), str(int(info["code"][0])))
        add(env.env_state(0), obs, policy.decode(obs))
    finally:
        env.close()
    return rec


# ---- drawing ------------------------------------------------------------------------------------


def _mpl():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return matplotlib, plt


STATUS_COLORS = (SEEN_COLOR, RECENT_COLOR, OCCLUDED_COLOR)
# Grid codes 0 free, 1 unknown, 2 occupied -> RGB (white, grey, black); RGB images skip the
# colormap on every frame.
_CODE_RGB = np.array([[255, 255, 255], [128, 128, 128], [0, 0, 0]], np.uint8)


def _value_rgb(values: np.ndarray) -> np.ndarray:
    """Values in [0, 1] (1 occupied) -> grey-level RGB uint8."""
    g = np.clip(255.0 * (1.0 - values), 0, 255).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=-1)


def _world_limits(rec: EpisodeRecord, margin: float = 1.0,
                  wall_reach: float = 8.0) -> tuple[float, float, float, float]:
    pts = np.concatenate([np.stack(rec.robot), rec.goal[None]])
    lo = np.minimum(pts.min(axis=0) - margin, -6.0)
    hi = np.maximum(pts.max(axis=0) + margin, 6.0)
    if rec.walls:  # the walls too, up to wall_reach beyond the robot's path and goal
        w = np.concatenate(rec.walls)
        lo = np.minimum(lo, np.maximum(w.min(axis=0), pts.min(axis=0) - wall_reach))
        hi = np.maximum(hi, np.minimum(w.max(axis=0), pts.max(axis=0) + wall_reach))
    return lo[0], hi[0], lo[1], hi[1]


WALL_COLOR = "#9a9a9a"
WALL_SEEN_COLOR = "#555555"


def draw_walls(ax, walls: list, seen=None, animated: bool = False) -> list:
    """The static obstacles as filled polygons (darker where `seen`); returns the patches."""
    from matplotlib.patches import Polygon as PolygonPatch
    patches = []
    for k, w in enumerate(walls):
        dark = seen is not None and k < len(seen) and seen[k]
        patch = PolygonPatch(w, closed=True, fc=WALL_SEEN_COLOR if dark else WALL_COLOR,
                             ec="k", lw=0.6, zorder=1, animated=animated)
        ax.add_patch(patch)
        patches.append(patch)
    return patches


def _grid_panel(ax, title: str, extent: float, robot_radius: float, fov_radius: float):
    """A grid panel; returns its image and the artists drawn over it (all animated)."""
    from matplotlib.patches import Circle
    ax.set_title(title, fontsize=9)
    im = ax.imshow(np.zeros((2, 2, 3), np.uint8), origin="lower",
                   extent=(-extent, extent, -extent, extent), interpolation="nearest")
    over = [ax.add_patch(Circle((0, 0), robot_radius, fill=False, ec=ROBOT_COLOR, lw=1.2)),
            ax.add_patch(Circle((0, 0), fov_radius, fill=False, ec="tab:green", lw=0.6, ls="--"))]
    ax.set_xticks([])
    ax.set_yticks([])
    return im, over


def render_animation(rec: EpisodeRecord, fps: float = 4.0, dpi: int = 80) -> list[np.ndarray]:
    """The frames (RGB uint8 arrays) of the animation of ``rec``."""
    _, plt = _mpl()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    panels = 3 + bool(rec.decoded)
    # Pixel sizes that are multiples of 16 (what H.264 encoders want).
    width_px, height_px = 352 * panels + 32, 384
    fig = plt.figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    widths = [1.35] + [1.0] * (panels - 1)
    gs = fig.add_gridspec(1, panels, width_ratios=widths, left=0.03, right=0.99, bottom=0.06,
                          top=0.88, wspace=0.08)
    ax = fig.add_subplot(gs[0])
    x0, x1, y0, y1 = _world_limits(rec)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    ax.plot(*rec.goal, marker="*", ms=14, color="tab:red", mec="k", zorder=5)
    walls = draw_walls(ax, rec.walls, rec.walls_seen[0] if rec.walls_seen else None)
    fov = Circle((0, 0), rec.fov_radius, fill=False, ec="tab:green", lw=0.8, ls="--", zorder=1)
    ax.add_patch(fov)
    scan = ax.scatter(np.zeros(0), np.zeros(0), s=9, c="tab:orange", zorder=2, lw=0)
    h = len(rec.humans[0])
    trails = [[Circle((0, 0), 0.1, fill=False, lw=1.0, zorder=3) for _ in range(h)]
              for _ in range(3)]
    for row, alpha in zip(trails, (0.4, 0.25, 0.1)):
        for c in row:
            c.set_alpha(alpha)
            ax.add_patch(c)
    humans = [Circle((0, 0), 0.1, fill=False, lw=1.8, zorder=4) for _ in range(h)]
    for c in humans:
        ax.add_patch(c)
    robot = Circle((0, 0), rec.robot_radius, fc=ROBOT_COLOR, ec="k", lw=0.8, zorder=6)
    ax.add_patch(robot)
    arrow = ax.quiver([0], [0], [0], [0], angles="xy", scale_units="xy", scale=1, width=0.006,
                      color="k", zorder=7)
    ax.legend(handles=[Line2D([], [], marker="o", ls="", mfc="none", mec=c, label=l)
                       for c, l in zip(STATUS_COLORS, ("seen now", "seen < 1 s ago", "occluded"))],
              loc="upper right", fontsize=7, framealpha=0.8)
    title = fig.text(0.5, 0.95, "", ha="center", va="center", fontsize=10)
    names = ["observation O_t", "ground truth G_t"] + (["PaS estimate"] if rec.decoded else [])
    ims, overlays = [], []
    for k, name in enumerate(names):
        gax = fig.add_subplot(gs[1 + k])
        im, over = _grid_panel(gax, name, rec.grid_extent, rec.robot_radius, rec.fov_radius)
        ims.append(im)
        overlays += over + list(gax.spines.values())  # frames drawn over the image

    # Blitting: the axes, ticks and legend are drawn once; each frame redraws only what moves.
    animated = (walls + [fov, scan] + [c for row in trails for c in row] + humans
                + [robot, arrow, title] + ims + overlays)
    for a in animated:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for t in range(rec.steps + 1):
        p, v = rec.robot[t], rec.robot_vel[t]
        robot.center = p
        fov.center = p
        arrow.set_offsets([p])
        arrow.set_UVC([v[0]], [v[1]])
        scan.set_offsets(rec.returns[t] if len(rec.returns[t]) else np.zeros((0, 2)))
        for k, patch in enumerate(walls):
            patch.set_facecolor(WALL_SEEN_COLOR if rec.walls_seen[t][k] else WALL_COLOR)
        for k, c in enumerate(humans):
            x, y, _, _, r = rec.humans[t][k]
            c.center, c.radius = (x, y), r
            c.set_edgecolor(STATUS_COLORS[rec.status[t][k]])
        for back, row in enumerate(trails, start=1):
            for k, c in enumerate(row):
                tb = max(t - back, 0)
                x, y, _, _, r = rec.humans[tb][k]
                c.center, c.radius = (x, y), r
                c.set_edgecolor(STATUS_COLORS[rec.status[tb][k]])
                c.set_visible(t - back >= 0)
        last = t == rec.steps
        note = f" -- {rec.outcome}" if last else ""
        title.set_text(f"{rec.method}   seed {rec.seed}   step {t}   t = {t * rec.time_step:5.2f} s"
                       f"{note}")
        ims[0].set_data(_CODE_RGB[rec.obs[t]])
        ims[1].set_data(_CODE_RGB[rec.gt[t]])
        if rec.decoded:
            ims[2].set_data(_value_rgb(rec.decoded[t]))
        canvas.restore_region(background)
        for a in animated:
            fig.draw_artist(a)
        frames.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return frames


def render_trajectory(rec: EpisodeRecord, path: Path, every: int = 8, dpi: int = 150) -> None:
    """The whole episode in one picture (PNG at ``path``, written atomically)."""
    matplotlib, plt = _mpl()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=dpi)
    x0, x1, y0, y1 = _world_limits(rec)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    robot = np.stack(rec.robot)
    humans = np.stack(rec.humans)  # (T + 1, H, 5)
    h = humans.shape[1]
    draw_walls(ax, rec.walls)
    cmap = matplotlib.colormaps["jet"]
    colors = [cmap(k / max(h - 1, 1)) for k in range(h)]
    ax.plot(robot[:, 0], robot[:, 1], color="k", lw=1.2, zorder=3)
    for k in range(h):
        ax.plot(humans[:, k, 0], humans[:, k, 1], color=colors[k], lw=0.8, zorder=2)
    times = list(range(0, rec.steps + 1, every))
    if times[-1] != rec.steps:
        times.append(rec.steps)
    for t in times:
        alpha = 0.15 + 0.85 * (t / max(rec.steps, 1))
        ax.add_patch(Circle(robot[t], rec.robot_radius, fc=ROBOT_COLOR, ec="k", lw=0.6,
                            alpha=alpha, zorder=5))
        ax.annotate(f"{t * rec.time_step:g}", robot[t], fontsize=6, ha="center", va="center",
                    zorder=6)
        for k in range(h):
            x, y, _, _, r = humans[t, k]
            ec = matplotlib.colors.to_rgba(STATUS_COLORS[rec.status[t][k]], 0.3 + 0.7 * alpha)
            fc = matplotlib.colors.to_rgba(colors[k], 0.5 * alpha)
            ax.add_patch(Circle((x, y), r, fc=fc, ec=ec, lw=1.6, zorder=4))
    ax.plot(*robot[0], marker="s", color="k", ms=5, zorder=6)
    ax.plot(*rec.goal, marker="*", ms=16, color="tab:red", mec="k", zorder=6)
    ax.legend(handles=[Line2D([], [], color="k", label="robot (labels: time [s])")] +
              [Line2D([], [], marker="o", ls="", mfc="none", mec=c, label=l)
               for c, l in zip(STATUS_COLORS, ("seen now", "seen < 1 s ago", "occluded"))],
              loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_title(f"{rec.method}, seed {rec.seed}: {rec.outcome} after "
                 f"{rec.steps * rec.time_step:g} s "
                 f"(disks every {every * rec.time_step:g} s, older fainter)", fontsize=9)
    fig.tight_layout()
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _write_video(frames: list[np.ndarray], path: Path, fps: float) -> None:
    """GIF or MP4 (by suffix) via imageio, through a temporary file and os.replace."""
    import imageio.v2 as imageio
    with atomic_replace(path, suffix=path.suffix) as tmp:
        if path.suffix == ".gif":
            # One palette for the whole clip (the frames share their few colours): much faster
            # than quantising every frame, and no colour flicker.
            from PIL import Image
            sample = np.concatenate(frames[::max(1, len(frames) // 8)] + [frames[-1]], axis=0)
            palette = Image.fromarray(sample).quantize(colors=128, dither=Image.Dither.NONE)
            images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE)
                      for f in frames]
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=round(1000.0 / fps), loop=0, optimize=False)
        else:
            with imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                    macro_block_size=16, ffmpeg_log_level="error") as w:
                for f in frames:
                    w.append_data(f)


# ---- command line -------------------------------------------------------------------------------


def pick_frames(rec: EpisodeRecord, n: int = 4, gap: int = 8) -> list[int]:
    """Up to `n` frames, in time order and at least `gap` steps apart, where the most humans
    inside the grid window are occluded (status 2): the frames that show occlusion inference."""
    scores = []
    for t, (robot, humans, status) in enumerate(zip(rec.robot, rec.humans, rec.status)):
        inside = np.all(np.abs(humans[:, :2] - robot) < rec.grid_extent, axis=1)
        scores.append(int(np.sum(inside & (status == 2))))
    chosen: list[int] = []
    for t in np.argsort(-np.asarray(scores), kind="stable"):
        if scores[t] == 0 or len(chosen) == n:
            break
        if all(abs(int(t) - c) >= gap for c in chosen):
            chosen.append(int(t))
    return sorted(chosen)


def tile(images: list[np.ndarray], titles: list[str] | None = None, axis: int = 1,
         dpi: int = 100) -> np.ndarray:
    """RGB images side by side (axis 1) or stacked (axis 0), padded white to a common size,
    each under its title."""
    if titles:
        _, plt = _mpl()
        titled = []
        for img, title in zip(images, titles):
            h, w = img.shape[:2]
            fig = plt.figure(figsize=(w / dpi, 0.35), dpi=dpi)
            fig.text(0.5, 0.5, title, ha="center", va="center", fontsize=11)
            fig.canvas.draw()
            band = np.asarray(fig.canvas.buffer_rgba())[..., :3]
            plt.close(fig)
            band = band[:, :w] if band.shape[1] >= w else np.pad(
                band, ((0, 0), (0, w - band.shape[1]), (0, 0)), constant_values=255)
            titled.append(np.concatenate([band, img[..., :3]], axis=0))
        images = titled
    other = 1 - axis
    size = max(img.shape[other] for img in images)
    padded = []
    for img in images:
        pad = [(0, 0), (0, 0), (0, 0)]
        pad[other] = (0, size - img.shape[other])
        padded.append(np.pad(img[..., :3], pad, constant_values=255))
    return np.concatenate(padded, axis=axis)


def _write_png(image: np.ndarray, path: Path) -> None:
    import imageio.v2 as imageio
    with atomic_replace(path, suffix=".png") as tmp:
        imageio.imwrite(tmp, image, format="PNG")


def _parser() -> argparse.ArgumentParser:
    from pas.cli import nonneg_int, positive_int
    from pas.eval.evaluate import ORCA_METHODS
    p = argparse.ArgumentParser(prog="python -m pas.render",
                                description="Animate one episode (GIF, MP4) and plot its "
                                            "trajectory (PNG).")
    p.add_argument("--method", choices=ORCA_METHODS, action="append", default=[],
                   help="model-based robot (repeatable)")
    p.add_argument("--checkpoint", metavar="DIR|FILE.pt", action="append", default=[],
                   help="learned policy: a run folder or one of its weights files (repeatable; "
                        "with more than one policy each goes into OUT/<label>/ and "
                        "OUT/seed<S>_trajectories.png shows them side by side)")
    p.add_argument("--label", action="append", default=[],
                   help="names of the policies, in the order --method, then --checkpoint "
                        "(default: their methods)")
    p.add_argument("--seed", type=nonneg_int, default=1000, help="episode seed (default 1000)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--config", metavar="F", action="append", default=[],
                   help="YAML file of overrides (repeatable)")
    p.add_argument("--set", metavar="K=V", action="append", default=[], dest="overrides",
                   help="override one value")
    p.add_argument("--fps", type=float, default=4.0, help="frames per second (4 = real time)")
    p.add_argument("--dpi", type=positive_int, default=80, help="animation resolution")
    p.add_argument("--traj-every", type=positive_int, default=8,
                   help="trajectory plot: disks every N steps (default 8 = 2 s)")
    p.add_argument("--frames", metavar="auto|T,T,...",
                   help="also seed<S>_frames.png: these animation frames stacked (auto: up to "
                        "4 frames with the most occluded humans inside the grid window)")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="torch device (checkpoint)")
    p.add_argument("--no-mp4", action="store_true", help="GIF and PNG only")
    return p


def _frame_list(text: str | None, rec: EpisodeRecord) -> list[int]:
    if not text:
        return []
    if text == "auto":
        return pick_frames(rec)
    try:
        ts = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"error: --frames: expected auto or steps like 10,20,30, got {text!r}")
    bad = [t for t in ts if not 0 <= t <= rec.steps]
    if bad:
        raise SystemExit(f"error: --frames: {bad} outside the episode's frames 0..{rec.steps}")
    return ts


def render_one(cfg, agent, args, argv: list[str], out: Path, label: str, source: str) -> dict:
    """Records and draws one policy's episode into `out`; returns its summary."""
    from pas.eval.evaluate import make_policy
    t0 = time.perf_counter()
    rec = record_episode(cfg, make_policy(cfg.method, cfg, agent), args.seed)
    t_rec = time.perf_counter() - t0
    frames = render_animation(rec, args.fps, args.dpi)
    t_draw = time.perf_counter() - t0 - t_rec
    out.mkdir(parents=True, exist_ok=True)
    stem = f"seed{args.seed}"
    files = [out / f"{stem}.gif"] + ([] if args.no_mp4 else [out / f"{stem}.mp4"])
    for f in files:
        _write_video(frames, f, args.fps)
    png = out / f"{stem}_trajectory.png"
    render_trajectory(rec, png, args.traj_every)
    files.append(png)
    stills = _frame_list(args.frames, rec)
    if stills:
        files.append(out / f"{stem}_frames.png")
        _write_png(tile([frames[t] for t in stills], axis=0), files[-1])
    wall = time.perf_counter() - t0
    summary = {
        "method": cfg.method, "label": label, "policy": source, "seed": args.seed,
        "outcome": rec.outcome,
        "steps": rec.steps, "time_s": rec.steps * rec.time_step, "frames": len(frames),
        "stills": stills, "files": [f.name for f in files],
        "command": "python -m pas.render " + shlex.join(argv),
        "config_hash": config_hash(cfg), "wall_time_s": round(wall, 2),
    }
    atomic_write_bytes(out / f"{stem}.json", (json.dumps(summary, indent=2) + "\n").encode())
    print(f"{label} seed {args.seed}: {rec.outcome} after {rec.steps} steps; {len(frames)} "
          f"frames drawn in {t_draw:.1f} s, total {wall:.1f} s -> "
          f"{', '.join(str(f) for f in files)}")
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    from pas.eval.evaluate import check_checkpoint, check_writable_dir, load_checkpoint_agent
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    args = parser.parse_args(argv)
    policies = [("method", m) for m in args.method] + [("checkpoint", c) for c in args.checkpoint]
    if not policies:
        parser.error("give --method or --checkpoint (each repeatable)")
    if args.label and len(args.label) != len(policies):
        parser.error(f"--label: {len(args.label)} given for {len(policies)} policies")
    if not (0 < args.fps <= 60):
        parser.error(f"--fps should be in (0, 60], got {args.fps}")
    out = Path(args.out)
    check_writable_dir(out)
    loaded = []
    try:  # every policy loads before any drawing
        for kind, what in policies:
            if kind == "checkpoint":
                check_checkpoint(what)
                base = load_config(args.config, args.overrides)
                agent = load_checkpoint_agent(what, args.device or base.train.device)
                cfg = load_config(args.config, args.overrides, base=agent.config)
            else:
                agent, cfg = None, load_config(args.config, args.overrides + [f"method={what}"])
            loaded.append((cfg, agent))
    except (ConfigError, FileNotFoundError) as e:
        raise SystemExit(f"error: {e}") from None
    labels = args.label or [cfg.method for cfg, _ in loaded]
    if len(set(labels)) != len(labels):
        parser.error(f"two policies would share the folder of label {labels}: give --label")
    if len(loaded) == 1:
        render_one(*loaded[0], args, argv, out, labels[0], policies[0][1])
        return 0
    summaries = [render_one(cfg, agent, args, argv, out / label, label, what)
                 for (cfg, agent), label, (_, what) in zip(loaded, labels, policies)]
    import imageio.v2 as imageio
    images = [imageio.imread(out / label / f"seed{args.seed}_trajectory.png")
              for label in labels]
    titles = [f"{label}: {s['outcome']} after {s['time_s']:.1f} s"
              for label, s in zip(labels, summaries)]
    side = out / f"seed{args.seed}_trajectories.png"
    _write_png(tile(images, titles, axis=1), side)
    print(f"-> {side}")
    return 0
