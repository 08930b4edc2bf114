"""Soak run of the simulated deployment chain: memory and latency over a long drive.

    python bench/soak.py --minutes 30 --out runs/soak            # the documented soak (>= 30 min)
    python bench/soak.py --minutes 2 --out /tmp/soak             # a quick look

Starts roscore on a free port, launch/sim.launch (fake robot + pas_driver + lcm hub, latency log
and ground-truth trace on) and pas.infer with the goal-seeking TorchScript policy of pas.export,
all on 127.0.0.1. Every 15 s a new goal (a random point within 4 m of the origin) keeps the robot
driving through the crowd. Every 5 s it samples the resident memory (VmRSS) of pas_driver,
pas_fake_robot and pas.infer; at the end it reads the driver's per-observation latency log.
Writes OUT/soak.json (summary: RSS first/last/max per process, latency p50/p99/max per
5-minute window and overall, observations answered, processes alive) and OUT/rss.csv.
Needs the CMake build of the ROS nodes (build*/ros/pas_ros, or $PAS_ROS_PACKAGE_DIR) and ROS 1.
Every process it starts is stopped by its PID (process group) at the end.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from pas.deploy.lcm_tools import free_port  # noqa: E402


def package_dir() -> Path:
    if os.environ.get("PAS_ROS_PACKAGE_DIR"):
        return Path(os.environ["PAS_ROS_PACKAGE_DIR"])
    cands = sorted(ROOT.glob("build*/ros/pas_ros/pas_driver"), key=lambda p: p.stat().st_mtime)
    if not cands:
        raise SystemExit("soak: no build*/ros/pas_ros/pas_driver: build the ROS nodes first")
    return cands[-1].parent


def stop(proc, timeout=10.0):
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout)


def node_pid(env, node):
    out = subprocess.run(["rosnode", "info", node], env=env, capture_output=True, text=True,
                         timeout=20).stdout
    m = re.search(r"Pid: (\d+)", out)
    return int(m.group(1)) if m else None


def child_pid(root: int, needle: str):
    """The PID of a descendant of `root` whose command line contains `needle` (pas.infer is
    started by roslaunch but is no ROS node, so rosnode cannot name it)."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    for pid in parents:
        p = pid
        while p in parents and p != root and p > 1:
            p = parents[p]
        if p == root and pid != root:
            try:
                if needle in (Path("/proc") / str(pid) / "cmdline").read_bytes().decode(errors="replace"):
                    return pid
            except OSError:
                pass
    return None


def rss_kb(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=1000)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    from pas.deploy import export as E
    from pas.config import load_config

    model = out / "goal.ts"
    E.export_goal_seeker(load_config([]), model)
    pkg = package_dir()
    ros_port, lcm_port = free_port(), free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{ros_port}", ROS_IP="127.0.0.1",
               ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(out / "ros_home"), PYTHONUNBUFFERED="1",
               ROS_PACKAGE_PATH=f"{pkg.parent}:{os.environ.get('ROS_PACKAGE_PATH', '/usr/share')}")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT / "python"), env.get("PYTHONPATH"))
                                        if p)
    latency = out / "latency.csv"
    procs = {}
    rng = random.Random(args.seed)
    samples = []
    try:
        procs["roscore"] = subprocess.Popen(["roscore", "-p", str(ros_port)], env=env,
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                            start_new_session=True)
        end = time.monotonic() + 30
        while subprocess.run(["rosparam", "list"], env=env, capture_output=True,
                             timeout=10).returncode != 0:
            if time.monotonic() > end:
                raise SystemExit("soak: roscore did not come up")
            time.sleep(0.3)
        procs["launch"] = subprocess.Popen(
            ["roslaunch", str(ROOT / "launch" / "sim.launch"), f"model:={model}",
             f"lcm_port:={lcm_port}", "kinematics:=holonomic", f"seed:={args.seed}",
             f"trace:={out / 'trace.csv'}", f"latency_log:={latency}"],
            env=env, stdout=open(out / "launch.log", "w"), stderr=subprocess.STDOUT,
            start_new_session=True)
        pids = {}
        end = time.monotonic() + 90
        while len(pids) < 3 and time.monotonic() < end:
            time.sleep(1.0)
            for node in ("/pas_driver", "/fake_robot"):
                if node not in pids:
                    pid = node_pid(env, node)
                    if pid:
                        pids[node] = pid
            if "pas.infer" not in pids:
                pid = child_pid(procs["launch"].pid, "pas.infer")
                if pid:
                    pids["pas.infer"] = pid
        print(f"soak: nodes {pids}; running {args.minutes} min", flush=True)
        t0 = time.time()
        next_goal = 0.0
        with open(out / "rss.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s"] + list(pids))
            while time.time() - t0 < args.minutes * 60:
                now = time.time() - t0
                if now >= next_goal:
                    x, y = rng.uniform(-4, 4), rng.uniform(-4, 4)
                    procs["goal"] = subprocess.Popen(
                        ["rostopic", "pub", "-1", "/move_base_simple/goal",
                         "geometry_msgs/PoseStamped",
                         f"{{header: {{frame_id: map}}, pose: {{position: {{x: {x:.2f}, y: {y:.2f}}}, "
                         f"orientation: {{w: 1.0}}}}}}"],
                        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                        start_new_session=True)
                    next_goal = now + 15.0
                row = [round(now, 1)] + [rss_kb(p) for p in pids.values()]
                samples.append(row)
                w.writerow(row)
                fh.flush()
                if procs["launch"].poll() is not None:
                    print("soak: roslaunch exited early", flush=True)
                    break
                time.sleep(5.0)
        alive = procs["launch"].poll() is None
    finally:
        stop(procs.get("goal"))
        stop(procs.get("launch"), 20)
        stop(procs.get("roscore"))

    lat = []
    if latency.is_file():
        with open(latency) as fh:
            for r in csv.DictReader(fh):
                try:
                    lat.append((float(r["scan_stamp"]), float(r["scan_receipt_to_cmd_ms"])))
                except (KeyError, ValueError):
                    pass
    # Windows by order: the driver's log keeps rows in time order but prints the stamp with 6
    # significant digits (10 s steps), so it cannot place rows in 5-minute windows itself.
    windows = []
    parts = max(1, round(args.minutes / 5))
    for k in range(parts):
        ms = [v for _, v in lat[k * len(lat) // parts:(k + 1) * len(lat) // parts]]
        if ms:
            windows.append({"part": f"{k + 1}/{parts}", "n": len(ms), "p50_ms": pct(ms, 0.5),
                            "p99_ms": pct(ms, 0.99), "max_ms": max(ms)})
    summary = {"minutes": args.minutes, "alive_at_end": alive, "observations_answered": len(lat),
               "latency_scan_receipt_to_cmd_ms": {
                   "p50": pct([v for _, v in lat], 0.5), "p99": pct([v for _, v in lat], 0.99),
                   "max": max((v for _, v in lat), default=None)},
               "latency_by_time_sixths" if parts == 6 else "latency_by_part": windows, "rss_kb": {}}
    for i, node in enumerate(pids, start=1):
        vals = [r[i] for r in samples if r[i] is not None]
        if vals:
            summary["rss_kb"][node] = {"first": vals[0], "last": vals[-1], "max": max(vals),
                                       "growth_after_first_minute": vals[-1] - vals[min(12, len(vals) - 1)]}
    (out / "soak.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    return 0 if alive else 1


if __name__ == "__main__":
    sys.exit(main())
