"""Property and stress tests of the core: ORCA crowds and the batched crowd env.

Kinds: property tests with hypothesis over parameters at the edges of their valid ranges and
degenerate geometry (coincident, overlapping and dense agents; duplicate obstacle vertices;
huge preferred velocities), invalid-parameter tests (every rule violation raises a clear error
naming the parameter), a batched stress test (a few thousand scenarios in CI, 1e5 scenarios x
200 steps with PAS_SLOW=1) and a memory test (1e5 resets).

Invariants checked after every step: every position and velocity finite; ORCA speeds within
max_speed (float64: 1e-6 relative; float32: 15% relative, the RVO2-exact solver's documented
unclamped rounding, which tiny horizons and speeds make large); the robot within robot_max_speed; grids hold only cell codes;
rewards and distances finite.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest
from hypothesis import given, strategies as st

from helpers import SLOW, peak_rss_kb, scale
from pas import _core
from pas.sim import orca
from pas.config import EnvConfig, LaserConfig, GridConfig, ScenarioConfig, config_to_dict

SIMS = {"float32": _core.OrcaSimulatorF32, "float64": _core.OrcaSimulatorF64}
# Relative slack of the speed limit: double is tight; float32 is RVO2-exact and unclamped, and with
# tiny horizons or speeds its linear program rounds by up to ~10% of max_speed (orca.h).
SPEED_TOL = {"float32": 0.15, "float64": 1e-6}
BAD_FLOATS = [math.nan, math.inf, -math.inf]

# ---- ORCA: random scenarios ---------------------------------------------------------------------

edge_time_step = st.sampled_from([1e-4, 0.01, 0.25, 1.0, 10.0])
edge_dist = st.sampled_from([0.0, 1e-3, 1.0, 10.0, 1e4])
edge_horizon = st.sampled_from([1e-4, 0.1, 5.0, 1e3])
edge_radius = st.sampled_from([0.0, 1e-4, 0.3, 2.0])
edge_speed = st.sampled_from([0.0, 1e-3, 1.0, 2.0, 50.0])


@st.composite
def spawns(draw, max_agents=60):
    """Agent positions: degenerate layouts as well as random ones."""
    kind = draw(st.sampled_from(["coincident", "pairs", "line", "tiny_box", "dense", "random"]))
    n = draw(st.integers(1, max_agents))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "coincident":
        p = np.tile(rng.uniform(-3, 3, 2), (n, 1))
    elif kind == "pairs":
        p = np.repeat(rng.uniform(-3, 3, ((n + 1) // 2, 2)), 2, axis=0)[:n]
    elif kind == "line":  # collinear, exactly overlapping at 0.3 m spacing
        p = np.column_stack([0.3 * np.arange(n), np.zeros(n)])
    elif kind == "tiny_box":
        p = rng.uniform(0, 1e-9, (n, 2))
    elif kind == "dense":  # the stress case: many agents in a 5 x 5 m square
        p = rng.uniform(0, 5, (n, 2))
    else:
        p = rng.uniform(-20, 20, (n, 2))
    return p


def pref_velocities(rng, n, scale_):
    v = rng.normal(size=(n, 2)) * scale_
    v[rng.random(n) < 0.2] = 0.0
    return v


def run_orca(sim, steps, rng, pref_scale, max_speeds, precision):
    for _ in range(steps):
        sim.set_pref_velocities(pref_velocities(rng, sim.num_agents, pref_scale))
        sim.do_step()
        p, v = sim.positions(), sim.velocities()
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(v))
        speed = np.hypot(v[:, 0].astype(np.float64), v[:, 1].astype(np.float64))
        assert np.all(speed <= max_speeds * (1 + SPEED_TOL[precision]) + 1e-6), \
            f"speed {speed.max()} over max {max_speeds[np.argmax(speed - max_speeds)]}"


@given(precision=st.sampled_from(["float32", "float64"]), time_step=edge_time_step,
       neighbor_dist=edge_dist, max_neighbors=st.sampled_from([0, 1, 10, 200]),
       time_horizon=edge_horizon, time_horizon_obst=edge_horizon, radius=edge_radius,
       max_speed=edge_speed, positions=spawns(), pref_scale=st.sampled_from([0.0, 1.0, 1e3]),
       obstacle=st.sampled_from([None, "square", "duplicates", "segment"]),
       seed=st.integers(0, 2**32 - 1))
def test_orca_random_scenarios_stay_finite_and_within_speed_property_test(
        precision, time_step, neighbor_dist, max_neighbors, time_horizon, time_horizon_obst,
        radius, max_speed, positions, pref_scale, obstacle, seed):
    rng = np.random.default_rng(seed)
    sim = SIMS[precision](time_step, neighbor_dist, max_neighbors, time_horizon,
                          time_horizon_obst, radius, max_speed)
    max_speeds = []
    for k, p in enumerate(positions):
        if k % 3 == 1:  # some agents with their own parameters and an initial velocity
            ms = float(rng.choice([0.0, max_speed, 3.0]))
            sim.add_agent(tuple(p), neighbor_dist, max_neighbors, time_horizon, time_horizon_obst,
                          float(rng.choice([0.0, radius, 1.0])), ms, tuple(rng.normal(size=2)))
            max_speeds.append(ms)
        else:
            sim.add_agent(tuple(p))
            max_speeds.append(max_speed)
    if obstacle == "square":
        sim.add_obstacle([(1, 1), (2, 1), (2, 2), (1, 2)])
    elif obstacle == "duplicates":  # duplicate and closing vertices, agents on a vertex
        sim.add_obstacle([(0.5, 0.5), (0.5, 0.5), (1.5, 0.5), (1.0, 1.5), (0.5, 0.5)])
        sim.add_agent((1.5, 0.5))
        max_speeds.append(max_speed)
    elif obstacle == "segment":
        sim.add_obstacle([(-1.0, 0.0), (1.0, 0.0)])
    sim.process_obstacles()
    run_orca(sim, 12, rng, pref_scale, np.array(max_speeds), precision)


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_dense_crowd_200_agents_in_5m_square_stress_test(precision):
    """200 agents uniformly in a 5 x 5 m square (heavily overlapping), RVO2 defaults."""
    rng = np.random.default_rng(7)
    for trial in range(scale(3, 50)):
        sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.5, precision=precision)
        positions = rng.uniform(0, 5, (200, 2))
        positions[:20] = positions[20:40]  # and 20 exactly coincident pairs
        for p in positions:
            sim.add_agent(tuple(p))
        run_orca(sim._sim, 40, rng, 1.5, np.full(200, 1.5), precision)


# ---- ORCA: invalid parameters always raise ------------------------------------------------------

CTOR = ["time_step", "neighbor_dist", "max_neighbors", "time_horizon", "time_horizon_obst",
        "radius", "max_speed"]
VALID = dict(time_step=0.25, neighbor_dist=10.0, max_neighbors=10, time_horizon=5.0,
             time_horizon_obst=5.0, radius=0.3, max_speed=1.0)


def invalid_values(name):
    if name == "max_neighbors":
        return st.sampled_from([-1, -(2**40)])
    strictly_positive = name in ("time_step", "time_horizon", "time_horizon_obst")
    bad = BAD_FLOATS + [-1e-30, -1.0, -1e300]
    if strictly_positive:
        bad += [0.0, -0.0]
    return st.sampled_from(bad)


@given(precision=st.sampled_from(["float32", "float64"]), name=st.sampled_from(CTOR), data=st.data())
def test_invalid_orca_parameters_always_raise_property_test(precision, name, data):
    value = data.draw(invalid_values(name))
    msg = "" if name == "max_neighbors" else name  # a negative count fails the int conversion
    # 1. As a simulator default.
    with pytest.raises((ValueError, TypeError, OverflowError), match=msg):
        orca.Simulator(**dict(VALID, **{name: value}), precision=precision)
    sim = orca.Simulator(**VALID, precision=precision)
    a = sim.add_agent((0.0, 0.0))
    if name == "time_step":
        with pytest.raises(ValueError, match=msg):
            sim.setTimeStep(value)
        assert sim.time_step == 0.25
        return
    # 2. As an agent's own parameter: refused, and nothing is half-added.
    with pytest.raises((ValueError, TypeError, OverflowError), match=msg):
        sim.add_agent((1.0, 0.0), **{name: value})
    assert sim.num_agents == 1
    # 3. Through a setter, where there is one.
    if name in ("radius", "max_speed"):
        setter = sim.set_agent_radius if name == "radius" else sim.set_agent_max_speed
        with pytest.raises(ValueError, match=msg):
            setter(a, value)
        assert getattr(sim, "agent_" + name)(a) == pytest.approx(VALID[name], rel=1e-6)


@given(precision=st.sampled_from(["float32", "float64"]), bad=st.sampled_from(BAD_FLOATS),
       which=st.sampled_from(["position", "velocity", "pref", "pref_batch", "obstacle", "add"]))
def test_non_finite_states_always_raise_property_test(precision, bad, which):
    s = SIMS[precision](0.25, 10, 10, 5, 5, 0.3, 1.0)
    a = s.add_agent((0.0, 0.0))
    s.add_agent((1.0, 0.0))
    call = {
        "position": lambda: s.set_agent_position(a, (bad, 0.0)),
        "velocity": lambda: s.set_agent_velocity(a, (0.0, bad)),
        "pref": lambda: s.set_agent_pref_velocity(a, (bad, bad)),
        "pref_batch": lambda: s.set_pref_velocities(np.array([[0.0, 0.0], [bad, 0.0]])),
        "obstacle": lambda: s.add_obstacle([(0.0, 0.0), (bad, 1.0), (1.0, 1.0)]),
        "add": lambda: s.add_agent((bad, 0.0)),
    }[which]
    before = s.positions().copy(), s.velocities().copy()
    with pytest.raises(ValueError):
        call()
    # The failed call changed nothing; the simulator still steps and stays finite.
    assert np.array_equal(s.positions(), before[0]) and np.array_equal(s.velocities(), before[1])
    s.set_pref_velocities(np.ones((2, 2)))
    s.do_step()
    assert np.all(np.isfinite(s.positions()))


# ---- the batched env -----------------------------------------------------------------------------

def env_params(**scenario):
    cfg = config_to_dict(EnvConfig())
    cfg.pop("grid_dtype")
    cfg.pop("num_threads")
    cfg["scenario"].update(scenario)
    return cfg


def make_buffers(core, n, grid_dtype="uint8"):
    g, so, sg, sd = core.grid_size, core.obs_frames, core.gt_frames, core.state_dim
    gdt = np.uint8 if grid_dtype == "uint8" else np.float16
    b = {"obs": np.zeros((n, so, g, g), gdt), "gt": np.zeros((n, sg, g, g), gdt),
         "state": np.zeros((n, sd), np.float32), "reward": np.zeros(n, np.float32),
         "terminated": np.zeros(n, np.uint8), "truncated": np.zeros(n, np.uint8),
         "info": np.zeros(n, np.int32), "min_dist": np.zeros(n, np.float32),
         "swept": np.zeros(n, np.uint8), "final_state": np.zeros((n, sd), np.float32),
         "episode_return": np.zeros(n, np.float32), "episode_length": np.zeros(n, np.int32)}
    core.set_buffers(b, grid_dtype)
    return b


def hostile_actions(rng, n, limit):
    a = rng.uniform(-3 * limit, 3 * limit, (n, 2)).astype(np.float32)
    pick = rng.random(n)
    a[pick < 0.05] = np.nan
    a[(pick >= 0.05) & (pick < 0.08)] = np.inf
    a[(pick >= 0.08) & (pick < 0.10)] = np.float32(-3e38)
    a[(pick >= 0.10) & (pick < 0.12), 1] = -np.inf
    return a


def check_batch(core, bufs, params, step, check_humans):
    s = params["scenario"]
    st_ = bufs["state"]
    assert np.all(np.isfinite(st_)), f"step {step}: non-finite robot state"
    assert np.all(np.isfinite(bufs["reward"])) and np.all(np.isfinite(bufs["min_dist"]))
    speed = np.hypot(st_[:, 2].astype(np.float64), st_[:, 3].astype(np.float64))
    assert np.all(speed <= s["robot_max_speed"] * (1 + 1e-6)), f"robot speed {speed.max()}"
    assert np.isin(bufs["info"], [0, 1, 2, 3, 4]).all()
    if bufs["obs"].dtype == np.uint8:
        assert bufs["obs"].max() <= 2 and bufs["gt"].max() <= 2
    else:
        assert np.isin(bufs["obs"], np.array([0, 0.5, 1], np.float16)).all()
    if check_humans:
        for i in range(core.num_envs):
            e = core.env_state(i)
            h = e["humans"]
            assert np.all(np.isfinite(h)), f"step {step} env {i}: non-finite human"
            hs = np.hypot(h[:, 2], h[:, 3])
            assert np.all(hs <= s["human_speed_max"] * (1 + 1e-6) + 1e-9), f"human speed {hs.max()}"
            assert np.all(np.isfinite(e["robot_position"]))


@st.composite
def edge_scenarios(draw):
    """Scenario, laser and grid parameters at the edges of their valid ranges."""
    r_min = draw(st.sampled_from([1e-3, 0.1, 0.3]))
    v_min = draw(st.sampled_from([0.0, 0.0, 0.5]))
    half = draw(st.sampled_from([0.5, 5.0, 50.0]))
    s = dict(
        time_step=draw(st.sampled_from([1e-3, 0.25, 2.0])),
        max_steps=draw(st.sampled_from([1, 2, 7, 200])),
        num_humans=draw(st.sampled_from([0, 1, 2, 6, 20])),
        human_radius_min=r_min,
        human_radius_max=r_min + draw(st.sampled_from([0.0, 0.1])),
        human_speed_min=v_min, human_speed_max=v_min + draw(st.sampled_from([0.0, 1.0, 5.0])),
        circle_radius=draw(st.sampled_from([1e-3, 1.0, 4.0, 100.0])),
        spawn_noise=draw(st.sampled_from([0.0, 1.0, 3.0])),
        spawn_gap=draw(st.sampled_from([0.0, 0.25])),
        orca_neighbor_dist=draw(st.sampled_from([0.0, 10.0, 1e4])),
        orca_time_horizon=draw(st.sampled_from([1e-3, 5.0, 100.0])),
        orca_time_horizon_obst=draw(st.sampled_from([1e-3, 5.0])),
        orca_radius_pad=draw(st.sampled_from([0.0, 0.01])),
        orca_safety_space=draw(st.sampled_from([0.0, 0.15, 1.0])),
        kinematics=draw(st.sampled_from(["holonomic", "unicycle"])),
        robot_radius=draw(st.sampled_from([1e-3, 0.3, 1.0])),
        robot_max_speed=draw(st.sampled_from([1e-3, 2.0, 100.0])),
        robot_max_accel=draw(st.sampled_from([1e-3, 1.0, 1e3])),
        unicycle_max_dv=draw(st.sampled_from([1e-3, 0.1, 10.0])),
        unicycle_max_dtheta=draw(st.sampled_from([1e-3, 0.25, 10.0])),
        start_half_width=half,
        min_start_goal_dist=draw(st.sampled_from([0.0, 0.5, 0.99])) * half * math.sqrt(2),
        discomfort_dist=draw(st.sampled_from([0.0, 0.25, 5.0])),
    )
    p = env_params(**s)
    full = draw(st.booleans())
    p["laser"].update(num_beams=draw(st.sampled_from([2, 7, 360])),
                      fov=math.tau if full else draw(st.sampled_from([0.1, math.pi])),
                      range_min=draw(st.sampled_from([0.0, 0.5])),
                      range_max=draw(st.sampled_from([0.6, 25.0])))
    p["grid"].update(size=draw(st.sampled_from([8, 24])),
                     resolution=draw(st.sampled_from([0.01, 0.1, 1.0])),
                     fov_radius=draw(st.sampled_from([0.0, 3.0, 50.0])),
                     heading_aligned=draw(st.booleans()))
    p["grid_source"] = draw(st.sampled_from(["scan", "analytic"]))
    p["obs_frames"] = draw(st.sampled_from([1, 4]))
    p["gt_frames"] = draw(st.sampled_from([1, 2]))
    return p


@given(params=edge_scenarios(), threads=st.sampled_from([1, 2]), seed=st.integers(0, 2**63 - 1),
       grid_dtype=st.sampled_from(["uint8", "float16"]))
def test_batch_env_edge_parameters_stay_finite_property_test(params, threads, seed, grid_dtype):
    try:
        core = _core.BatchEnv(8, params, seed, threads)
    except RuntimeError as e:  # an infeasible crowd is refused with a clear message
        assert "could not place" in str(e) or "robot start" in str(e)
        return
    bufs = make_buffers(core, 8, grid_dtype)
    rng = np.random.default_rng(seed % 2**32)
    limit = params["scenario"]["robot_max_speed"]
    for step in range(15):
        try:
            core.step(hostile_actions(rng, 8, limit))
        except RuntimeError as e:  # an auto-reset onto an infeasible seed
            assert "could not place" in str(e)
            return
        check_batch(core, bufs, params, step, check_humans=step % 5 == 4)


def _stress(num_envs, steps, param_sets, threads, seed):
    """Batched stress: `param_sets` parameter draws x `num_envs` envs x `steps` steps."""
    rng = np.random.default_rng(seed)
    kinds = [
        dict(),  # the paper scenario
        dict(spawn_noise=0.0, spawn_gap=0.0),  # exact circle: everyone meets at the origin
        dict(num_humans=40, circle_radius=2.0, spawn_noise=2.5, spawn_gap=0.0,
             human_radius_min=0.1, human_radius_max=0.15),  # dense crowd in a 5 x 5 m square
        dict(human_speed_min=0.0, human_speed_max=0.0),  # frozen crowd
        dict(kinematics="unicycle", robot_max_speed=0.5, num_humans=4,
             human_radius_min=0.3, human_radius_max=0.3, orca_safety_space=0.25),
        dict(time_step=1e-3, robot_max_accel=1e3),
        dict(time_step=2.0, human_speed_max=5.0, robot_max_speed=50.0),
    ]
    scenarios = 0
    env_steps = 0
    t0 = time.perf_counter()
    for k in range(param_sets):
        params = env_params(**kinds[k % len(kinds)])
        params["scenario"]["max_steps"] = steps
        # Small grids and scans keep the stress about the dynamics; the sensors are fuzzed apart.
        params["laser"].update(num_beams=int(rng.choice([90, 360])))
        params["grid"].update(size=32, resolution=0.2)
        params["grid_source"] = str(rng.choice(["scan", "analytic"]))
        core = _core.BatchEnv(num_envs, params, int(rng.integers(0, 2**40)), threads)
        bufs = make_buffers(core, num_envs)
        limit = params["scenario"]["robot_max_speed"]
        for step in range(steps):
            a = hostile_actions(rng, num_envs, limit) if step % 4 else \
                core.orca_actions(True, {})
            core.step(a)
            check_batch(core, bufs, params, step, check_humans=step % 50 == 49)
        scenarios += num_envs
        env_steps += num_envs * steps
        if SLOW:
            print(f"  stress: {scenarios} scenarios, {env_steps} env steps, "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)
    return scenarios, env_steps, time.perf_counter() - t0


def test_batched_random_scenarios_ci_stress_test():
    scenarios, env_steps, dt = _stress(num_envs=400, steps=50, param_sets=7, threads=2, seed=1)
    print(f"{scenarios} scenarios, {env_steps} env steps in {dt:.1f} s "
          f"({env_steps / dt:.0f} steps/s)")
    assert scenarios >= 2800


@pytest.mark.slow
def test_batched_1e5_scenarios_x_200_steps_stress_test():
    """PAS_SLOW=1: 1e5 scenarios x 200 steps (100 parameter draws x 1000 envs)."""
    scenarios, env_steps, dt = _stress(num_envs=1000, steps=200, param_sets=100, threads=2, seed=2)
    print(f"{scenarios} scenarios, {env_steps} env steps in {dt:.1f} s "
          f"({env_steps / dt:.0f} steps/s)")
    assert scenarios >= 100_000


# ---- the batched env: invalid parameters always raise -------------------------------------------

def _rules():
    """(section, key, invalid values) from the typed config's documented ranges."""
    out = []
    for section, cls in (("scenario", ScenarioConfig), ("laser", LaserConfig), ("grid", GridConfig)):
        for f in dataclasses.fields(cls):
            default = f.default
            if isinstance(default, bool) or isinstance(default, str):
                continue
            lo, hi, lo_open = f.metadata.get("lo"), f.metadata.get("hi"), f.metadata.get("lo_open")
            bad = []
            if isinstance(default, float):
                bad += BAD_FLOATS
            if lo is not None:
                bad.append(lo - 1 if isinstance(default, int) else lo - 1e-3 * max(1, abs(lo)))
                if lo_open:
                    bad.append(type(default)(lo))
            if hi is not None:
                bad.append(hi + 1 if isinstance(default, int) else hi + 1e-3 * max(1, abs(hi)))
            if bad:
                out.append((section, f.name, bad))
    return out


RULES = _rules()


@given(rule=st.sampled_from(RULES), data=st.data())
def test_invalid_env_parameters_always_raise_naming_them_property_test(rule, data):
    section, key, bad = rule
    value = data.draw(st.sampled_from(bad))
    params = env_params()
    params[section][key] = value
    with pytest.raises((ValueError, TypeError)) as err:
        _core.BatchEnv(1, params, 0)
    assert f"{section}.{key}" in str(err.value) or (
        key == "human_radius_min" and "human_radius_max" in str(err.value)) or (
        key == "human_speed_min" and "human_speed_max" in str(err.value)), str(err.value)


def test_memory_stays_flat_over_1e5_resets():
    core = _core.BatchEnv(1, env_params(), 0)
    make_buffers(core, 1)
    for s in range(5000):
        core.reset_env(0, s)
    before = peak_rss_kb()
    t0 = time.perf_counter()
    n = 100_000
    for s in range(n):
        core.reset_env(0, s)
    dt = time.perf_counter() - t0
    growth = peak_rss_kb() - before
    print(f"{n} resets in {dt:.1f} s, peak RSS +{growth} kB")
    assert growth < 4 * 1024, f"peak RSS grew by {growth} kB over {n} resets"


# ---- regressions of findings of this suite ------------------------------------------------------

def test_reset_failing_in_a_worker_thread_raises_instead_of_aborting_regression():
    """An episode reset that throws on a worker thread (here: a robot start that cannot be
    sampled for seed 1) used to call std::terminate and kill the interpreter."""
    import os
    import subprocess
    import sys
    import textwrap

    import pas

    code = textwrap.dedent("""
        import math
        from pas import _core
        from pas.config import EnvConfig, config_to_dict
        p = config_to_dict(EnvConfig()); p.pop("grid_dtype"); p.pop("num_threads")
        p["scenario"].update(num_humans=0, start_half_width=1.0,
                             min_start_goal_dist=math.sqrt(2) - 1e-3)
        try:
            _core.BatchEnv(2, p, 0, 2)
        except RuntimeError as e:
            print("refused:", e)
    """)
    # The child imports the same pas as this process (scripts/sanitize.sh: the ASan build in
    # build-asan/py, whose files are symlinks, so the path is not resolved).
    here = os.path.dirname(os.path.dirname(os.path.abspath(pas.__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env=env)
    assert r.returncode == 0, f"aborted (rc {r.returncode}): {r.stderr[-500:]}"
    assert "refused: could not sample a robot start" in r.stdout


def test_single_beam_partial_fov_is_refused_regression():
    """One beam over a partial field of view has no beam spacing: it divided by zero."""
    with pytest.raises(ValueError, match="laser.num_beams"):
        _core.Laser({"num_beams": 1, "fov": 1.0})
    with pytest.raises(ValueError, match="laser.num_beams"):
        _core.GridBuilder({}, {"num_beams": 1, "fov": 1.0})
    _core.Laser({"num_beams": 1})  # a full circle with one beam is well defined
