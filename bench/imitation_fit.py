"""Can a network compute the ORCA robot's actions from what it reads? An offline fit.

    python bench/imitation_fit.py --config configs/quick_fast.yaml --config configs/turtlebot.yaml
        --set env.grid.heading_aligned=true model.action_dist=squashed model.state_frame=robot
        [--inputs detections,grids] [--frames 40000] [--epochs 20] [--out F.json]

Frames of episodes driven by the teacher (``ppo.imitation``, default obs-orca) with Gaussian
noise on its actions (``--noise``, a fraction of each action limit) so that they also visit the
states a learner's mistakes lead to, each labelled with the teacher's action there (as the
distribution's sample u, ``LimitSquash.preimage``, exactly as ``ppo.imitation`` stores it);
training episodes from seed 3,000,000, held-out ones from 4,000,000. Fitted by the training
loss of ``ppo.imitation`` alone (``pas.learn.ppo.imitation_loss``: the squared distance of the two
actions as fractions of each limit, summed over the two axes) and scored on the held-out frames
with the same distance, for each input:

- ``detections``: what the teacher itself reads, as a vector: per human (by identity) the
  detected position and finite-difference velocity in the robot's frame and a seen flag (zeros
  when not detected), with the robot's state in its frame; a 2 x 128 tanh MLP. How well the
  teacher's function can be fitted at all (it acts at its limits, with switches);
- ``grids``: the config's own policy network (encoder over the grid stack, state, GRU, actor;
  the latent mean) on windows of ``--window`` steps whose first ``--burn-in`` steps warm the
  GRU and are not scored. What the learner's representation allows.

Then ``--dagger`` rounds for the grid policy (DAgger): frames driven by the fitted policy itself
(with the same noise), labelled by the teacher, scored before they join the data (the policy's
distance on its own states, and that of a detections MLP fitted to the same data, on the same
frames), then the policy fitted further on everything. After each fit, the policy's closed-loop
rates on ``--episodes`` episodes of the selection seeds (100 on), and the teacher's on the same.
Also the distance of a constant answer (the mean label), the ceiling of knowing nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from pas.config import load_config  # noqa: E402
from pas.eval.episodes import run_episodes, success_summary  # noqa: E402
from pas.learn.agent import Agent, AgentPolicy, configure_torch  # noqa: E402
from pas.learn.models import build_model, input_channels  # noqa: E402
from pas.learn.models.actions import squash_for  # noqa: E402
from pas.learn.models.state import RobotFrame  # noqa: E402
from pas.learn.ppo import imitation_loss  # noqa: E402
from pas.learn.ppo.storage import grid_to_float  # noqa: E402
from pas.sim.envs import CrowdVectorEnv  # noqa: E402
from pas.sim.orca_policy import OrcaPolicy  # noqa: E402

TRAIN_SEEDS, HELD_OUT_SEEDS, SCORE_SEEDS = 3_000_000, 4_000_000, 100


def action_limits(cfg) -> np.ndarray:
    s = cfg.env.scenario
    if s.kinematics == "unicycle":
        return np.array([s.unicycle_max_dv, s.unicycle_max_dtheta], np.float32)
    return np.full(2, s.robot_max_accel * s.time_step, np.float32)


def detection_features(env_state: dict, num_humans: int, prev: dict, step: int,
                       dt: float) -> np.ndarray:
    """Per human: (x, y, vx, vy) in the robot's frame and a seen flag; `prev` keeps each
    human's last detected position and step (the core's tracker's finite difference)."""
    theta = float(env_state["robot_heading"])
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, s], [-s, c]])
    out = np.zeros((num_humans, 5), np.float32)
    for x, y, _, h in env_state["detections"]:
        h = int(h)
        if h < 0:
            continue
        p = np.array([x, y])
        last = prev.get(h)
        v = (p - last[0]) / dt if last is not None and last[1] == step - 1 else np.zeros(2)
        prev[h] = (p, step)
        out[h, :2] = rot @ (p - env_state["robot_position"])
        out[h, 2:4] = rot @ v
        out[h, 4] = 1.0
    return out.reshape(-1)


def collect(cfg, frames: int, num_envs: int, seed_base: int, noise: float, rng,
            driver=None) -> dict:
    """``frames`` frames (T steps x num_envs envs, time-major) labelled with the teacher's
    actions, driven by the teacher or by `driver` (a policy of the episode runner), with noise."""
    envs = CrowdVectorEnv(num_envs, cfg.env, seed_base=seed_base)
    teacher = OrcaPolicy(cfg.ppo.imitation or "obs-orca", cfg)
    if driver is not None:
        driver.reset(num_envs)
    squash = squash_for(cfg)
    limits = action_limits(cfg)
    H = cfg.env.max_humans()
    C = input_channels(cfg)
    key = "gt" if cfg.model.grid_input == "gt" else "grid"
    T = frames // num_envs
    obs, _ = envs.reset(seed=seed_base)
    data = {"grid": np.zeros((T, num_envs, C, *obs[key].shape[2:]), np.uint8),
            "state": np.zeros((T, num_envs, obs["state"].shape[1]), np.float32),
            "start": np.zeros((T, num_envs), np.float32),
            "det": np.zeros((T, num_envs, 5 * H), np.float32),
            "u": np.zeros((T, num_envs, 2), np.float32)}
    start = np.ones(num_envs, np.float32)
    prev = [dict() for _ in range(num_envs)]
    steps = np.zeros(num_envs, np.int64)
    for t in tqdm(range(T), desc=f"frames from seed {seed_base}", leave=False):
        a = teacher.act(envs, obs, None).astype(np.float32)
        acted = a if driver is None else driver.act(envs, obs, start.astype(bool))
        data["grid"][t] = obs[key][:, -C:]
        data["state"][t] = obs["state"]
        data["start"][t] = start
        for i in range(num_envs):
            if start[i]:
                prev[i].clear()
                steps[i] = 0
            data["det"][t, i] = detection_features(envs.env_state(i), H, prev[i], int(steps[i]),
                                                   cfg.env.scenario.time_step)
        u = torch.from_numpy(a)
        if squash is not None:
            u = squash.preimage(u, torch.from_numpy(obs["state"]))
        data["u"][t] = u.numpy()
        noisy = acted + noise * limits * rng.standard_normal(a.shape).astype(np.float32)
        obs, _, term, trunc, _ = envs.step(np.clip(noisy, -limits, limits))
        start = (term | trunc).astype(np.float32)
        steps += 1
    return {k: torch.from_numpy(v) for k, v in data.items()}


def fit_detections(cfg, train: dict, held: dict, epochs: int, batch: int, squash, seed: int):
    """The detections MLP fitted to `train`; returns its held-out distance after each epoch and
    a function giving its distance on other frames."""
    torch.manual_seed(seed)
    frame = RobotFrame() if cfg.model.state_frame == "robot" else nn.Identity()

    def inputs(d):
        x = torch.cat([frame(d["state"]), d["det"]], -1)
        return x.reshape(-1, x.shape[-1])

    x, y = inputs(train), train["u"].reshape(-1, 2)
    xh, yh = inputs(held), held["u"].reshape(-1, 2)
    mu, sd = x.mean(0), x.std(0).clamp_min(1e-3)
    net = nn.Sequential(nn.Linear(x.shape[1], 128), nn.Tanh(), nn.Linear(128, 128), nn.Tanh(),
                        nn.Linear(128, 2))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    curve = []
    for _ in tqdm(range(epochs), desc="detections MLP", leave=False):
        for idx in torch.randperm(len(x)).split(batch):
            loss = imitation_loss(net((x[idx] - mu) / sd), y[idx], squash)
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            curve.append(float(imitation_loss(net((xh - mu) / sd), yh, squash)))

    @torch.no_grad()
    def distance_on(d: dict) -> float:
        return float(imitation_loss(net((inputs(d) - mu) / sd), d["u"].reshape(-1, 2), squash))

    return curve, distance_on


def windows(d: dict, length: int) -> list[tuple[int, int]]:
    T, N = d["state"].shape[:2]
    return [(t, n) for t in range(0, T - length + 1, length) for n in range(N)]


def window_batch(d: dict, picks, length: int) -> dict:
    t0 = torch.tensor([t for t, _ in picks])
    n = torch.tensor([k for _, k in picks])
    ts = t0[None, :] + torch.arange(length)[:, None]  # (L, B)
    return {k: d[k][ts, n[None, :]] for k in ("grid", "state", "start", "u")}


def window_distance(model, w: dict, burn_in: int, squash, grad: bool) -> torch.Tensor:
    """The imitation distance of `model` over a batch of windows (L, B, ...), each started from
    a zero GRU state, its first `burn_in` steps not scored."""
    L, B = w["state"].shape[:2]
    start = w["start"].clone()
    start[0] = 1.0
    noise = torch.zeros(L * B, model.latent_dim) if model.is_gaussian else None
    with torch.set_grad_enabled(grad):
        ev = model.evaluate(grid_to_float(w["grid"]), w["state"],
                            torch.zeros(B, model.rnn_hidden), start, torch.zeros(L, B, 2),
                            noise=noise)
        return imitation_loss(ev["mean"][burn_in:].reshape(-1, 2),
                              w["u"][burn_in:].reshape(-1, 2), squash)


def data_distance(model, d: dict, length: int, burn_in: int, squash) -> float:
    model.eval()
    w = windows(d, length)
    return float(np.mean([float(window_distance(model, window_batch(d, w[k:k + 64], length),
                                                burn_in, squash, False))
                          for k in range(0, len(w), 64)]))


def fit_grids(cfg, train: dict, held: dict, epochs: int, batch: int, length: int,
              burn_in: int, squash, seed: int, model=None):
    """The config's policy network fitted to the labels of `train` (a fresh one, or `model`
    further); returns it and its held-out distance after each epoch."""
    torch.manual_seed(seed)
    model = build_model(cfg) if model is None else model
    params = [p for name, p in model.named_parameters()
              if not name.startswith(("gt_vae", "critic", "log_std"))]
    opt = torch.optim.Adam(params, lr=1e-3)
    model.refresh_norm_stats(grid_to_float(train["grid"].reshape(-1, *train["grid"].shape[2:])
                                           [::7]), reset=True)

    train_w = windows(train, length)
    per_batch = max(1, batch // (length - burn_in))
    curve = []
    for _ in tqdm(range(epochs), desc="grid policy", leave=False):
        model.train()
        order = np.random.default_rng(seed).permutation(len(train_w))
        seed += 1
        for k in range(0, len(order), per_batch):
            loss = window_distance(model, window_batch(
                train, [train_w[i] for i in order[k:k + per_batch]], length), burn_in, squash, True)
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(params, 0.5)
            opt.step()
        curve.append(data_distance(model, held, length, burn_in, squash))
    return model, curve


def closed_loop(cfg, policy, episodes: int, num_envs: int) -> dict:
    """Success, collision and timeout rates of `policy` on seeds 100.. (the selection seeds,
    not the test seeds)."""
    env = CrowdVectorEnv(num_envs, cfg.env, seed_base=SCORE_SEEDS)
    records, _ = run_episodes(env, policy, episodes, SCORE_SEEDS)
    return success_summary(records)


def grids_with_dagger(cfg, args, train: dict, held: dict, squash, rng) -> dict:
    """The grid policy fitted on the teacher's frames, then ``--dagger`` rounds: frames driven
    by the fitted policy itself (with the same noise), labelled by the teacher, added to the
    data and fitted further; its distance on its own frames (before each refit) and its
    closed-loop rates after each fit."""
    rounds, model, data = [], None, train
    for k in range(args.dagger + 1):
        t = time.time()
        model, curve = fit_grids(cfg, data, held, args.epochs, args.batch, args.window,
                                 args.burn_in, squash, args.seed + 100 * k, model)
        row = {"frames": int(data["u"].shape[0] * data["u"].shape[1]),
               "held_out_distance": curve, "final": curve[-1], "fit_s": time.time() - t}
        if args.episodes:
            row["closed_loop"] = closed_loop(cfg, AgentPolicy(Agent(cfg, model)), args.episodes,
                                             args.envs)
        if k < args.dagger:
            own = collect(cfg, args.frames, args.envs, TRAIN_SEEDS + 100_000 * (k + 1),
                          args.noise, rng, driver=AgentPolicy(Agent(cfg, model)))
            row["own_frames_distance"] = data_distance(model, own, args.window, args.burn_in,
                                                       squash)
            # The teacher's own inputs on the same frames, fitted to the same data: what the
            # learner's states ask of any network, against what the grids leave it.
            _, distance_on = fit_detections(cfg, data, held, args.epochs, args.batch, squash,
                                            args.seed + 100 * k)
            row["detections_own_frames_distance"] = distance_on(own)
            data = {key: torch.cat([data[key], own[key]], dim=1) for key in data}
        rounds.append(row)
        print(f"grids round {k}: held-out distance {curve[-1]:.3f}"
              + (f", closed loop {row['closed_loop']}" if "closed_loop" in row else ""),
              flush=True)
    return {"rounds": rounds, "final": rounds[-1]["final"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", action="append", required=True)
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--inputs", default="detections,grids")
    ap.add_argument("--frames", type=int, default=40_000)
    ap.add_argument("--held-out", type=int, default=8_000)
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--noise", type=float, default=0.3)
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--batch", type=int, default=256, help="scored frames per gradient step")
    ap.add_argument("--window", type=int, default=16)
    ap.add_argument("--burn-in", type=int, default=4)
    ap.add_argument("--dagger", type=int, default=0, help="rounds of the policy's own frames")
    ap.add_argument("--episodes", type=int, default=200,
                    help="closed-loop episodes after each fit of the grid policy (0: none)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    inputs = args.inputs.split(",")
    unknown = sorted(set(inputs) - {"detections", "grids"})
    if unknown:
        raise SystemExit(f"--inputs: unknown input {unknown[0]!r} (detections, grids)")
    cfg = load_config(args.config, args.set)
    configure_torch(args.threads)
    squash = squash_for(cfg)
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    train = collect(cfg, args.frames, args.envs, TRAIN_SEEDS, args.noise, rng)
    held = collect(cfg, args.held_out, args.envs, HELD_OUT_SEEDS, args.noise, rng)
    result = {"config": args.config, "set": args.set, "frames": args.frames,
              "held_out": args.held_out, "noise": args.noise, "epochs": args.epochs,
              "collect_s": time.time() - t0}
    with torch.no_grad():
        mean_u = squash.unit(train["u"].reshape(-1, 2)).mean(0) if squash else None
        yh = held["u"].reshape(-1, 2)
        target = squash.unit(yh) if squash else yh
        const = mean_u if squash else train["u"].reshape(-1, 2).mean(0)
        result["constant"] = float((target - const).pow(2).sum(-1).mean())
        result["teacher_at_limit"] = float((target.abs() > 0.99).float().mean())
    for name in inputs:
        t = time.time()
        if name == "detections":
            curve, _ = fit_detections(cfg, train, held, args.epochs, args.batch, squash,
                                      args.seed)
            result[name] = {"held_out_distance": curve, "final": curve[-1], "fit_s": time.time() - t}
        else:
            result[name] = grids_with_dagger(cfg, args, train, held, squash, rng)
        print(f"{name}: held-out distance {result[name]['final']:.3f} (constant "
              f"{result['constant']:.3f}) in {time.time() - t:.0f} s", flush=True)
    if args.episodes:
        result["teacher_closed_loop"] = closed_loop(cfg, OrcaPolicy(
            cfg.ppo.imitation or "obs-orca", cfg), args.episodes, args.envs)
    text = json.dumps(result, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
