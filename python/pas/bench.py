"""Throughput of the simulation core: ``python -m pas.bench [--json] [--repeats N] [--quick]``.

Figures (medians over repeats, one thread unless named):
  env_steps_per_s          paper scenario, 16 envs in one batched call, laser + both grids +
                           the 4-frame stack, random actions (core call only, no Python per env)
  env_steps_per_s_2threads the same with two worker threads
  env_steps_per_s_analytic the same with the exact analytic-shadow observation grid
  orca_agent_steps_per_s   1000-agent ORCA crowd (float32), agent-steps per second
  orca_6_agent_step_us     one ORCA step of the paper's 6 humans (float32)
  laser_scans_per_s        1440-beam scans against 6 humans, through the binding
  observation_grid_us      O_t from a scan + detections, through the binding
  ground_truth_grid_us     G_t, through the binding
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time

import numpy as np

from pas import _core, orca
from pas.config import EnvConfig
from pas.envs import _params_of, make_buffers


def _median_rate(fn, work: float, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        rates.append(work / (time.perf_counter() - t0))
    return statistics.median(rates)


def bench_env(steps: int, repeats: int, threads: int = 1, source: str = "scan",
              num_envs: int = 16) -> float:
    cfg = EnvConfig(grid_source=source)
    env = _core.BatchEnv(num_envs, _params_of(cfg), 2000, threads)
    env.set_buffers(make_buffers(num_envs, cfg), "uint8")
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-2, 2, (num_envs, 2)).astype(np.float32) for _ in range(64)]

    def run():
        for t in range(steps):
            env.step(actions[t % 64])

    run()  # warm-up
    return _median_rate(run, steps * num_envs, repeats)


def _orca_crowd(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.3)  # about 0.3 agents per square metre
    sim = orca.Simulator(0.25, 10.0, 10, 5.0, 5.0, 0.3, 1.0)
    pos = rng.uniform(-side / 2, side / 2, (n, 2))
    for p in pos:
        sim.add_agent(tuple(p))
    goals = -pos
    return sim, goals


def bench_orca(n: int, steps: int, repeats: int) -> float:
    sim, goals = _orca_crowd(n)

    def run():
        for _ in range(steps):
            g = goals - sim.positions()
            d = np.linalg.norm(g, axis=1, keepdims=True)
            sim.set_pref_velocities(np.where(d > 1, g / np.maximum(d, 1e-9), g).astype(np.float32))
            sim.do_step()

    run()
    return _median_rate(run, steps * n, repeats)


def bench_calls(fn, calls: int, repeats: int) -> float:
    def run():
        for _ in range(calls):
            fn()

    run()
    return 1e6 / _median_rate(run, calls, repeats)  # microseconds per call


def run_all(quick: bool = False, repeats: int = 5) -> dict:
    s = 0.2 if quick else 1.0
    rng = np.random.default_rng(1)
    laser_params = {"num_beams": 1440}
    grid_params = {}
    laser = _core.Laser(laser_params)
    grids = _core.GridBuilder(grid_params, laser_params)
    center = np.zeros(2)
    disks = np.column_stack([rng.uniform(-3.5, 3.5, (6, 2)), rng.uniform(0.3, 0.4, 6)])
    disks = disks[np.linalg.norm(disks[:, :2], axis=1) > 0.8]
    ranges, hits = laser.scan(center, 0.0, disks)
    detected = disks[[i for i in range(len(disks)) if np.any((hits == i) & (ranges < 3))]]

    out = {
        "env_steps_per_s": bench_env(int(400 * s), repeats),
        "env_steps_per_s_2threads": bench_env(int(400 * s), repeats, threads=2),
        "env_steps_per_s_analytic": bench_env(int(200 * s), repeats, source="analytic"),
        "orca_agent_steps_per_s": bench_orca(1000, int(40 * s) or 5, repeats),
        "orca_6_agent_step_us": 1e6 / bench_orca(6, int(4000 * s), repeats) * 6,
        "laser_scans_per_s": 1e6 / bench_calls(lambda: laser.scan(center, 0.0, disks),
                                               int(4000 * s), repeats),
        "observation_grid_us": bench_calls(
            lambda: grids.observation_from_scan(center, 0.0, ranges, detected), int(4000 * s),
            repeats),
        "ground_truth_grid_us": bench_calls(lambda: grids.ground_truth(center, 0.0, disks),
                                            int(4000 * s), repeats),
    }
    out["env_step_us"] = 1e6 / out["env_steps_per_s"]
    out["orca_agent_step_us"] = 1e6 / out["orca_agent_steps_per_s"]
    out["machine"] = {"python": platform.python_version(), "processor": platform.processor(),
                      "system": platform.platform()}
    out["repeats"] = repeats
    return out


TARGETS = {
    "env_steps_per_s": (">=", 65000.0),
    "orca_agent_step_us": ("<=", 0.9),  # 1.5 x RVO2 with LTO (0.6 us)
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pas.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per figure (median)")
    ap.add_argument("--quick", action="store_true", help="fewer iterations (smoke test)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    res = run_all(args.quick, args.repeats)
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


if __name__ == "__main__":
    sys.exit(main())
