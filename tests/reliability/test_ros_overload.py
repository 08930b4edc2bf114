"""Overload of the simulated deployment chain: 2x nominal message rate, 500 detections a frame.

Kinds: fault-injection / overload test with real processes (slow; PAS_SLOW=1). The chain of
tests/test_ros_chain.py (roscore, launch/sim.launch: fake robot + pas_driver + lcm hub, and
pas.infer) runs 10 s at its nominal rates, then faults/ros_flood.py doubles /scan, /odom and
/dr_spaam_detections and replaces every detections message by 500 people, for 30 s.

Expected (issue "Overload"): the control period stays bounded (observations every
time_step = 0.25 s, none later than 0.5 s), old data is dropped (every observation is built
from a scan at most 0.35 s old: no backlog), queues do not grow (pas_driver's RSS grows
< 16 MB and is flat over the last 20 s; scan-to-command latency does not grow), and no process
dies.
"""

from __future__ import annotations

import csv
import os
import re
import statistics
import subprocess
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.ros]

from helpers import SLOW  # noqa: E402

if not SLOW:
    pytest.skip("slow reliability test: run with PAS_SLOW=1", allow_module_level=True)

from test_ros_chain import M, chain, _connect  # noqa: E402,F401  (module-scoped chain fixture)

FLOOD = Path(__file__).resolve().parent / "faults" / "ros_flood.py"


def _pid(env, node):
    out = subprocess.run(["rosnode", "info", node], env=env, capture_output=True, text=True,
                         timeout=20).stdout
    m = re.search(r"Pid: (\d+)", out)
    return int(m.group(1)) if m else None


def _rss_kb(pid):
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def _latencies(path, since_seq=0):
    with open(path) as fh:
        return [(int(r["obs_seq"]), float(r["scan_receipt_to_cmd_ms"])) for r in csv.DictReader(fh)
                if int(r["obs_seq"]) > since_seq]


def test_double_rate_and_500_detections_keep_control_period_bounded_overload_test(chain):
    env, procs = chain["env"], chain["procs"]
    driver = _pid(env, "/pas_driver")
    assert driver, "pas_driver not found"
    lc = _connect(chain["url"])
    obs = []  # (receipt wall time, seq, scan stamp [s])
    lc.subscribe(M.OBS_CHANNEL, lambda c, d: obs.append(
        (time.time(), *(lambda m: (m.seq, m.utime * 1e-6))(M.decode_observation(d)))))
    rss = []

    goals = []
    corners = [(4.0, 4.0), (-4.0, -4.0), (4.0, -4.0), (-4.0, 4.0)]

    def pump(seconds):
        """Handles LCM, samples the driver's RSS every second and sets a far goal every 4 s
        (observations flow only while a goal is active)."""
        end = time.monotonic() + seconds
        next_sample = next_goal = 0.0
        while time.monotonic() < end:
            lc.handle_timeout(20)
            if time.monotonic() >= next_sample:
                rss.append((time.time(), _rss_kb(driver)))
                next_sample = time.monotonic() + 1.0
            if time.monotonic() >= next_goal:
                x, y = corners[len(goals) % 4]
                goals.append(subprocess.Popen(
                    ["rostopic", "pub", "-1", "/move_base_simple/goal", "geometry_msgs/PoseStamped",
                     f"{{header: {{frame_id: map}}, pose: {{position: {{x: {x}, y: {y}}}, "
                     "orientation: {w: 1.0}}}"], env=env, stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL))
                next_goal = time.monotonic() + 4.0

    pump(10.0)
    t_flood = time.time()
    n_base = len(obs)
    flood = subprocess.Popen(["/usr/bin/python3", str(FLOOD), "--factor", "2", "--detections",
                              "500", "--seconds", "30"], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    try:
        pump(31.0)
    finally:
        out = flood.communicate(timeout=30)[0]
        for g in goals:
            if g.poll() is None:
                g.terminate()
                g.wait(5)
    print(out.strip().splitlines()[-1] if out.strip() else "flood: no output")
    assert "flood sent" in out, out[-2000:]

    during = [o for o in obs if o[0] > t_flood + 2.0]
    assert len(during) >= 100, f"only {len(during)} observations in 28 s of overload"
    periods = [b[0] - a[0] for a, b in zip(during, during[1:])]
    ages = [t - stamp for t, _, stamp in during]
    print(f"baseline {n_base} obs; overload: {len(during)} obs, period median "
          f"{statistics.median(periods):.3f} s max {max(periods):.3f} s, scan age p99 "
          f"{sorted(ages)[int(0.99 * len(ages))]:.3f} s")
    assert abs(statistics.median(periods) - 0.25) < 0.05  # measured 0.224 s: see docs/reliability.md
    assert max(periods) <= 0.5, "control period not bounded under overload"
    assert sorted(ages)[int(0.99 * len(ages))] <= 0.35, "observations built from old scans"
    # Queues do not grow: RSS flat, latency flat.
    base_rss = max(k for t, k in rss if t <= t_flood)
    flood_rss = [k for t, k in rss if t > t_flood]
    late = [k for t, k in rss if t > t_flood + 10]
    print(f"pas_driver RSS: baseline {base_rss} kB, overload max {max(flood_rss)} kB")
    assert max(flood_rss) - base_rss < 16 * 1024
    assert max(late) - min(late) < 4 * 1024, "pas_driver memory keeps growing"
    lat = [ms for seq, ms in _latencies(chain["latency"]) if seq > during[0][1]]
    assert len(lat) >= 40, f"only {len(lat)} latency records under overload"
    first, last = statistics.median(lat[:20]), statistics.median(lat[-20:])
    print(f"scan receipt -> cmd latency median first {first:.1f} ms, last {last:.1f} ms")
    assert last < max(3 * first, first + 50), "latency grows under overload"
    assert procs["launch"].poll() is None, "a node died under overload"
    assert procs["infer"].poll() is None, "pas.infer died under overload"
