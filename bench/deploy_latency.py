"""Deployment latency: inference alone, and scan -> cmd_vel on the simulated chain.

    python bench/deploy_latency.py --model policy.ts [--seconds 30] [--out result.json]
    python bench/deploy_latency.py --checkpoint docs/results/pas_vae   # exports it first
    python bench/deploy_latency.py --goal-seeker                         # the scripted policy

Inference alone: PolicyRunner.step on recorded-shape observations (random grids), after the
warm-up, one thread, as pas.infer runs it (guarded decode included). Chain: roscore on 127.0.0.1,
launch/sim.launch (fake robot, pas_driver, tcpq hub, pas.infer), the driver's latency log: from
the scan's header stamp (when the fake robot published it) to the driver publishing the cmd_vel
that answers it. Needs the CMake build (<build>/ros/pas_ros) and ROS 1.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.lcm_tools import free_port  # noqa: E402


def pct(xs):
    a = np.asarray(xs, float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


def bench_inference(model: Path, calls: int) -> dict:
    from pas.deploy.infer import PolicyRunner

    r = PolicyRunner(model, threads=1)
    r.warm_up(20)
    rng = np.random.default_rng(0)
    o = M.types.observation_t()
    o.utime, o.seq, o.schema_version, o.episode_id, o.kinematics = 1, 1, M.SCHEMA_VERSION, 1, \
        r.kin_code
    o.time_step, o.resolution = r.time_step, r.resolution
    o.num_frames, o.rows, o.cols = r.frames, r.rows, r.cols
    o.num_cells = r.frames * r.rows * r.cols
    o.x, o.y = 3.0, -2.0
    lat = []
    for k in range(calls):
        o.seq = k + 1
        o.grid = rng.integers(0, 3, o.num_cells, dtype=np.uint8).tobytes()
        data = o.encode()
        t = time.perf_counter()
        r.step(M.decode_observation(data))
        lat.append((time.perf_counter() - t) * 1e3)
    return pct(lat)


def bench_chain(model: Path, kinematics: str, seconds: float, tmp: Path) -> dict:
    pkg = sorted(ROOT.glob("build*/ros/pas_ros/pas_driver"), key=lambda p: p.stat().st_mtime)
    if not pkg:
        raise SystemExit("no build*/ros/pas_ros: build with CMake first")
    ros_port, lcm_port = free_port(), free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{ros_port}", ROS_IP="127.0.0.1",
               ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(tmp / "ros"),
               ROS_PACKAGE_PATH=f"{pkg[-1].parent.parent}:/usr/share")
    log = tmp / "latency.csv"
    core = subprocess.Popen(["roscore", "-p", str(ros_port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    launch = None
    try:
        time.sleep(3)
        # Start far from the goal so that the run is not cut short by arriving.
        launch = subprocess.Popen(
            ["roslaunch", str(ROOT / "launch" / "sim.launch"), f"model:={model}",
             f"kinematics:={kinematics}", f"lcm_port:={lcm_port}", f"latency_log:={log}",
             "min_start_goal_dist:=6.5"], env=env, stdout=open(tmp / "launch.log", "w"),
            stderr=subprocess.STDOUT, start_new_session=True)
        time.sleep(seconds)
    finally:
        for p in (launch, core):
            if p is not None and p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()
    with open(log) as f:
        rows = list(csv.DictReader(f))
    if len(rows) < 3:
        raise SystemExit(f"only {len(rows)} answers; see {tmp / 'launch.log'}")
    rows = rows[2:]  # the first answers include the subscription handshakes
    return {"scan_to_cmd_vel_ms": pct([float(r["scan_to_cmd_ms"]) for r in rows]),
            "driver_obs_to_cmd_ms": pct([float(r["obs_to_cmd_ms"]) for r in rows]),
            "inference_process_ms": pct([float(r["inference_ms"]) for r in rows])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--model")
    src.add_argument("--checkpoint")
    src.add_argument("--goal-seeker", action="store_true")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--calls", type=int, default=500)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from pas.deploy.export import export_goal_seeker, export_policy, read_metadata

    tmp = Path(tempfile.mkdtemp(prefix="pas_latency_"))
    if args.model:
        model = Path(args.model).resolve()
    elif args.checkpoint:
        from pas.learn.agent import load_agent

        model = tmp / "policy.ts"
        export_policy(load_agent(args.checkpoint), model, source=args.checkpoint)
    else:
        from pas.config import load_config

        model = tmp / "goal.ts"
        export_goal_seeker(load_config([]), model)
    meta = read_metadata(model)
    res = {"model": str(model), "method": meta["method"], "kinematics": meta["kinematics"],
           "machine": f"{os.cpu_count()} cores", "inference_alone_ms": bench_inference(
               model, args.calls)}
    res.update(bench_chain(model, meta["kinematics"], args.seconds, tmp))
    print(json.dumps(res, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
