"""Throughput of the simulation core: ``python -m pas.bench [--json] [--repeats N] [--quick]``.

Figures (medians over repeats, one thread unless named):
  env_steps_per_s          paper scenario, 16 envs in one batched call, laser + both grids +
                           the 4-frame stack, random actions (core call only, no Python per env)
  env_steps_per_cpu_s      the same per second of this thread's CPU time: one core's
                           throughput even when other processes share the machine
  env_steps_per_s_2threads the same with two worker threads
  env_steps_per_s_analytic the same with the exact analytic-shadow observation grid
  env_steps_per_s_corridor the same in the wall scenarios (configs/corridor.yaml, corner.yaml)
  env_steps_per_s_corner   with the paper's 6 humans, so that only the walls differ;
                           env_step_us_<layout> and wall_step_ratio_<layout> (its step time over
                           the open scenario's) beside them (docs/walls.md: within 2x)
  orca_agent_steps_per_s   1000-agent ORCA crowd (float32; RVO2's Circle example scaled to 1000
                           agents), agent-steps per second; orca_agent_step_us its inverse
  orca_6_agent_step_us     one ORCA step of the paper's 6 humans (float32)
  python_orca_6_agent_step_us  the same through pas.sim.orca from Python (what a Python-RVO2 user pays)
  laser_scans_per_s        1440-beam scans against 6 humans (C++ loop)
  observation_grid_us      O_t from a scan + detections (C++ loop)
  ground_truth_grid_us     G_t (C++ loop)

With ``--learning``, the pieces of one PPO update of the quick PaS-VAE preset (8-16-32-32-16
channels, 16 envs x 32 steps, 128-frame minibatches of 4 whole env sequences, one torch thread,
random inputs), milliseconds:
  learn_act_step_ms              one acting step of the 16 envs (encoder, GRU, heads; no grad)
  learn_minibatch_encoder_ms     forward + backward of a minibatch through encoder, GRU, heads
  learn_minibatch_latents_ms     the same reusing the stored latents (the epochs that skip the
                                 encoder): the GRU over stretches between episode starts
  learn_minibatch_steploop_ms    the same with the GRU stepped frame by frame (the old pass)
  learn_gt_latents_ms            the frozen GT encoder over the rollout's 512 G_t (PaS targets)
                                 in 128-frame chunks; _one_batch_ms in one batch
  learn_norm_refresh_ms / _stride4_ms  the BatchNorm refresh over all 512 frames / over 128

With ``--training [--preset quick|paper|NAME] [--steps N] [--threads K] [--set KEY=VALUE ...]``,
instead: a short real training (``pas.learn.timing``) of the preset (quick: configs/quick_fast.yaml,
the preset of the shipped policy and the paper table; paper: configs/paper.yaml +
configs/pas_vae.yaml; NAME: configs/NAME.yaml, the current folder's or the shipped one) with a GT-VAE of
random weights written to a temporary folder and no validation inside the run, timed over the
warm loop (every update but the first):
  train_frames_per_s   env frames trained per second of wall time
  share                wall-time shares: inference (acting), simulation, update and its pieces
                       (pas_targets, gae, forward_loss, backward, optimizer_step, norm_refresh);
                       with --async-collect acting overlaps the update (shares sum past 1) and
                       wait_actor is the learner's wait for the actor thread
  cores, torch_threads, device, preset, steps (warm frames), updates, load_average_1min
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from pas import _core
from pas.sim import orca
from pas.config import EnvConfig
from pas.sim.envs import core_params, make_buffers
from pas.learn.timing import PIECES, short_run_config, timed_training
from pas.resources import find_data
from pas.util import PasError


def _median_rate(fn, work: float, repeats: int, clock=time.perf_counter) -> float:
    rates = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        rates.append(work / (clock() - t0))
    return statistics.median(rates)


def bench_env(steps: int, repeats: int, threads: int = 1, source: str = "scan",
              num_envs: int = 16, clock=time.perf_counter,
              config: EnvConfig | None = None) -> float:
    cfg = config or EnvConfig(grid_source=source)
    env = _core.BatchEnv(num_envs, core_params(cfg), 2000, threads)
    env.set_buffers(make_buffers(num_envs, cfg), cfg.grid_dtype)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-2, 2, (num_envs, 2)).astype(np.float32) for _ in range(64)]

    def run():
        for t in range(steps):
            env.step(actions[t % 64])

    run()  # warm-up
    return _median_rate(run, steps * num_envs, repeats, clock)


def bench_calls(fn, calls: int, repeats: int) -> float:
    def run():
        for _ in range(calls):
            fn()

    run()
    return 1e6 / _median_rate(run, calls, repeats)  # microseconds per call


WALL_LAYOUTS = ("corridor", "corner")


def wall_config(layout: str) -> EnvConfig:
    """The shipped wall scenario ``configs/<layout>.yaml`` with the paper's crowd of 6."""
    from pas.config import load_config
    return load_config([find_data(f"configs/{layout}.yaml")],
                       [f"env.scenario.num_humans={EnvConfig().scenario.num_humans}"]).env


def _median(fn, repeats: int) -> float:
    fn()  # warm-up
    return statistics.median(fn() for _ in range(repeats))


def run_all(quick: bool = False, repeats: int = 5) -> dict:
    s = 0.2 if quick else 1.0
    k = _core.bench
    n_calls = max(200, int(20000 * s))
    out = {
        "env_steps_per_s": bench_env(int(400 * s), repeats),
        # CPU time of this (single) thread: what one core does, however busy the machine is.
        "env_steps_per_cpu_s": bench_env(int(400 * s), repeats, clock=time.thread_time),
        "env_steps_per_s_2threads": bench_env(int(400 * s), repeats, threads=2),
        "env_steps_per_s_analytic": bench_env(int(100 * s), repeats, source="analytic"),
        "orca_agent_step_us": _median(
            lambda: k.orca_circle_us_per_agent_step(1000, max(5, int(50 * s))), repeats),
        "orca_6_agent_step_us": _median(lambda: k.orca_paper_us_per_step(n_calls), repeats),
        "laser_scan_us": _median(lambda: k.laser_scan_us(n_calls), repeats),
        "observation_grid_us": _median(lambda: k.observation_grid_us(n_calls), repeats),
        "ground_truth_grid_us": _median(lambda: k.ground_truth_grid_us(n_calls), repeats),
    }
    for layout in WALL_LAYOUTS:
        rate = bench_env(int(400 * s), repeats, config=wall_config(layout))
        out[f"env_steps_per_s_{layout}"] = rate
        out[f"env_step_us_{layout}"] = 1e6 / rate
        out[f"wall_step_ratio_{layout}"] = out["env_steps_per_s"] / rate
    sim, goals = _python_orca(6)
    out["python_orca_6_agent_step_us"] = bench_calls(sim.do_step, int(5000 * s), repeats)
    out["env_step_us"] = 1e6 / out["env_steps_per_s"]
    out["orca_agent_steps_per_s"] = 1e6 / out["orca_agent_step_us"]
    out["laser_scans_per_s"] = 1e6 / out["laser_scan_us"]
    out["machine"] = {"python": platform.python_version(), "processor": platform.processor(),
                      "system": platform.platform(), "cpus": os.cpu_count(),
                      "load_average_1min": os.getloadavg()[0]}
    out["repeats"] = repeats
    return out


def run_learning(quick: bool = False, repeats: int = 5) -> dict:
    import torch

    from pas.config import load_config
    from pas.learn.models import build_model

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        cfg = load_config(overrides=["method=pas-vae", "model.encoder=vae", "model.grid_input=obs",
                                     "model.sequence=true", "model.channels=[8,16,32,32,16]"])
        torch.manual_seed(0)
        m = build_model(cfg)
        N, T, B, C, g = 16, 32, 4, 4, cfg.env.grid.size
        if quick:
            T = 8
        codes = torch.randint(0, 3, (T, N, C, g, g), dtype=torch.uint8)
        grids = codes.float() / 2
        state, hidden0 = torch.randn(T, B, 4), torch.zeros(B, m.rnn_hidden)
        starts = torch.zeros(T, B)
        starts[T // 3, 0] = starts[2 * T // 3, 2] = 1.0  # two episode starts, as in a rollout
        actions, noise = torch.randn(T, B, 2), torch.randn(T, B, m.latent_dim)
        latents = torch.randn(T, B, m.reads_dim)
        mb = grids[:, :B]

        def act():
            with torch.no_grad():
                m.step(grids[0], torch.randn(N, 4), torch.zeros(N, m.rnn_hidden), torch.zeros(N))

        def minibatch(grid, lat):
            ev = m.evaluate(grid, state, hidden0, starts, actions, noise, latents=lat)
            loss = ev["logprob"].mean() + ev["value"].mean()
            if ev["z"] is not None:
                loss = loss + ev["z"].pow(2).mean()
            m.zero_grad(set_to_none=True)
            loss.backward()

        def steploop():
            h, feats = hidden0, []
            for t in range(T):
                f, h = m.core(latents[t], state[t], h, starts[t])
                feats.append(f)
            mean, value = m.heads(torch.stack(feats).reshape(T * B, -1))
            logp = m.distribution(mean).log_prob(actions.reshape(T * B, -1)).sum(-1)
            m.zero_grad(set_to_none=True)
            (logp.mean() + value.mean()).backward()

        gts = grids[:, :, -1:].reshape(T * N, 1, g, g)
        flat = grids.reshape(T * N, C, g, g)

        def timed(fn, calls):  # milliseconds per call, median over repeats
            return bench_calls(fn, calls, repeats) / 1e3

        calls = 2 if quick else 5
        return {
            "learn_act_step_ms": timed(act, 4 * calls),
            "learn_minibatch_encoder_ms": timed(lambda: minibatch(mb, None), calls),
            "learn_minibatch_latents_ms": timed(lambda: minibatch(None, latents), calls),
            "learn_minibatch_steploop_ms": timed(steploop, calls),
            "learn_gt_latents_ms": timed(lambda: [m.gt_latent(c) for c in gts.split(128)], 1),
            "learn_gt_latents_one_batch_ms": timed(lambda: m.gt_latent(gts), 1),
            "learn_norm_refresh_ms": timed(lambda: m.refresh_norm_stats(flat), 1),
            "learn_norm_refresh_stride4_ms": timed(
                lambda: m.refresh_norm_stats(grids[::4].reshape(-1, C, g, g)), 1),
        }
    finally:
        torch.set_num_threads(threads)


# The quick preset is the one the shipped policy and the paper table are trained with.
PRESETS = {"quick": ("quick_fast.yaml",), "paper": ("paper.yaml", "pas_vae.yaml")}


def training_config(preset: str, steps: int, threads: int | None, overrides=(),
                    configs_dir: Path | None = None):
    """The preset's config for a short timed training (``pas.learn.timing.short_run_config``):
    total steps rounded up to at least two updates, one validation episode at the end only, no
    checkpoint inside the run."""
    from pas.config import load_config

    names = PRESETS.get(preset, (preset if preset.endswith(".yaml") else f"{preset}.yaml",))
    if configs_dir is not None:
        files = [configs_dir / name for name in names]
    else:  # configs/NAME.yaml of the current folder, else the shipped preset (pas.resources)
        files = [find_data(name if "/" in name else f"configs/{name}") for name in names]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise PasError(f"--preset {preset}: no {', '.join(missing)}")
    return short_run_config(load_config(files, list(overrides)), steps, threads)


def run_training(preset: str = "quick", steps: int = 5000, threads: int | None = None,
                 overrides=(), device: str | None = None, async_collect: bool = False) -> dict:
    """Times a short real training of `preset` (see the module docstring)."""
    extra = [*overrides, *([f"train.device={device}"] if device else []),
             *(["train.async_collect=true"] if async_collect else [])]
    cfg = training_config(preset, steps, threads, extra)
    res = timed_training(cfg)
    items = list(res.items())
    at = list(res).index("device") + 1  # the preset beside the device, as before
    return {**dict(items[:at]), "preset": preset, **dict(items[at:]),
            "lower_bound": flop_lower_bound(cfg)}


def flop_lower_bound(cfg, batch: int = 256, repeats: int = 3) -> dict:
    """A lower bound on the time per trained frame of `cfg`: the encoder convolutions every
    frame needs (acting, the frozen GT-VAE's PaS target, the epochs that re-run the encoder,
    the BatchNorm refresh), counted by torch's FlopCounterMode, at the encoder's own measured
    forward + backward throughput on one thread (batch `batch`), spread over every core. The
    GRU, the heads and the simulation are left out, so a real loop can only be slower."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from pas.learn.models import build_model

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = build_model(cfg)
        size = cfg.env.grid.size
        grid = torch.rand(batch, model.in_channels, size, size)
        gt = torch.rand(batch, 1, size, size)

        def fwd_bwd():
            mean, logvar = model.encoder(grid)  # (features, None) for the plain CNN
            (mean.sum() + (logvar.sum() if logvar is not None else 0)).backward()

        def timed_fwd_bwd() -> float:
            t0 = time.perf_counter()
            fwd_bwd()
            return time.perf_counter() - t0

        with FlopCounterMode(display=False) as counter, torch.no_grad():
            model.encoder(grid)
        forward = counter.get_total_flops() / batch
        with FlopCounterMode(display=False) as counter:
            fwd_bwd()
        forward_backward = counter.get_total_flops() / batch
        target = 0.0
        if model.gt_vae is not None:
            with FlopCounterMode(display=False) as counter, torch.no_grad():
                model.gt_vae.encoder(gt)
            target = counter.get_total_flops() / batch
        timed_fwd_bwd()  # warm-up
        seconds = min(timed_fwd_bwd() for _ in range(repeats))  # the best: a bound
    finally:
        torch.set_num_threads(threads)
    ppo = cfg.ppo
    encoder_epochs = ppo.update_epochs if ppo.encoder_epochs == 0 else ppo.encoder_epochs
    per_frame = (forward * (1 + 1 / ppo.norm_refresh_stride) + target
                 + forward_backward * encoder_epochs)
    gflops = forward_backward * batch / seconds / 1e9
    cores = os.cpu_count() or 1
    return {"mflop_per_frame": per_frame / 1e6, "encoder_gflops_1thread": gflops,
            "cores": cores, "frames_per_s": cores * gflops * 1e9 / per_frame}


def _python_orca(n: int):
    """The paper's 6-human crowd through pas.sim.orca, as a Python-RVO2 user would drive it."""
    sim = orca.Simulator(0.25, 10.0, 5, 5.0, 5.0, 0.46, 1.0)
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    for a in angles:
        sim.add_agent((4 * np.cos(a), 4 * np.sin(a)))
        sim.set_agent_pref_velocity(sim.num_agents - 1, (-np.cos(a), -np.sin(a)))
    return sim, None


TARGETS = {
    "env_steps_per_s": (">=", 65000.0),
    "env_steps_per_cpu_s": (">=", 65000.0),
    "orca_agent_step_us": ("<=", 0.9),  # 1.5 x RVO2 with LTO (0.6 us)
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pas.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per figure (median)")
    ap.add_argument("--quick", action="store_true", help="fewer iterations (smoke test)")
    ap.add_argument("--learning", action="store_true",
                    help="also time the pieces of a quick-preset PPO update (torch, 1 thread)")
    ap.add_argument("--training", action="store_true",
                    help="time a short real training of --preset instead (see above)")
    ap.add_argument("--preset", default="quick",
                    help="quick, paper or the name of a file in configs/ (with --training)")
    ap.add_argument("--steps", type=int, default=5000,
                    help="env steps of the timed training, rounded up to >= 2 updates")
    ap.add_argument("--threads", type=int, help="torch threads (default: the preset's)")
    ap.add_argument("--device", choices=("auto", "cpu", "cuda"), help="train.device")
    ap.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                    help="config overrides of the timed training")
    ap.add_argument("--async-collect", action="store_true",
                    help="the timed training collects in an actor thread (pas.train's flag)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    if args.steps < 1:
        ap.error("--steps must be >= 1")
    if args.training:
        res = run_training(args.preset, args.steps, args.threads, args.set, args.device,
                           args.async_collect)
        print(json.dumps(res) if args.json else json.dumps(res, indent=2))
        return 0
    res = run_all(args.quick, args.repeats)
    if args.learning:
        res.update(run_learning(args.quick, args.repeats))
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"{'figure':28s} {'value':>14s}  target")
    for k, v in res.items():
        if not isinstance(v, float):
            continue
        t = TARGETS.get(k)
        tgt = ""
        if t:
            ok = v >= t[1] if t[0] == ">=" else v <= t[1]
            tgt = f"{t[0]} {t[1]:g}  {'met' if ok else 'NOT met'}"
        print(f"{k:28s} {v:14,.2f}  {tgt}")
    return 0
