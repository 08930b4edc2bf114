"""Tests of pas.orca: golden replay against RVO2 (float32, bit-exact), the RVO2-like API, input
validation and degenerate geometry."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from pas.sim import orca

GOLDEN_DIR = Path(__file__).parent / "data" / "orca_golden"
GOLDEN_FILES = sorted(GOLDEN_DIR.glob("*.json"))


def _simulator_for(scenario: dict, precision: str = "float32") -> orca.Simulator:
    sim = orca.Simulator(scenario["params"]["timeStep"], 10, 10, 5, 5, 0.3, 1.0,
                         precision=precision)
    for agent in scenario["agents"]:
        sim.add_agent(agent["position"], agent["neighborDist"], agent["maxNeighbors"],
                      agent["timeHorizon"], agent["timeHorizonObst"], agent["radius"],
                      agent["maxSpeed"], agent["velocity"])
    for obstacle in scenario.get("obstacles", []):
        sim.add_obstacle(obstacle["vertices"])
    sim.process_obstacles()
    return sim


def test_golden_files_are_present():
    assert GOLDEN_FILES, f"no scenario in {GOLDEN_DIR}"


@pytest.mark.parametrize("path", GOLDEN_FILES, ids=lambda p: p.stem)
def test_golden_replay_is_bit_exact(path: Path):
    scenario = json.loads(path.read_text())
    sim = _simulator_for(scenario)
    exact_steps = 0
    for k, step in enumerate(scenario["steps"], start=1):
        sim.set_pref_velocities(np.asarray(step["pref_velocities"], dtype=np.float64))
        sim.do_step()
        positions, velocities = sim.positions(), sim.velocities()
        assert positions.dtype == np.float32
        # The recorded numbers are float32 values stored exactly.
        ref_p = np.asarray(step["positions"], dtype=np.float32)
        ref_v = np.asarray(step["velocities"], dtype=np.float32)
        np.testing.assert_allclose(positions, ref_p, rtol=0, atol=1e-5, err_msg=f"step {k}")
        np.testing.assert_allclose(velocities, ref_v, rtol=0, atol=1e-5, err_msg=f"step {k}")
        exact_steps += bool(np.array_equal(positions, ref_p) and np.array_equal(velocities, ref_v))
        for i, ids in enumerate(step["agent_neighbors"]):
            assert sim.agent_neighbors(i) == ids, f"step {k} agent {i}"
    n = len(scenario["steps"])
    assert exact_steps == n, f"{exact_steps}/{n} steps bit-exact"


def test_golden_replay_through_rvo2_names_matches_batch_api():
    scenario = json.loads(GOLDEN_FILES[-1].read_text())
    batch, single = _simulator_for(scenario), _simulator_for(scenario)
    for step in scenario["steps"][:10]:
        batch.set_pref_velocities(step["pref_velocities"])
        for i, v in enumerate(step["pref_velocities"]):
            single.setAgentPrefVelocity(i, tuple(v))
        batch.do_step()
        single.doStep()
    for i in range(single.getNumAgents()):
        assert single.getAgentPosition(i) == tuple(float(x) for x in batch.positions()[i])
        assert single.getAgentVelocity(i) == tuple(float(x) for x in batch.velocities()[i])


def test_rvo2_like_api_smoke():
    sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0)
    a = sim.addAgent((-3.0, 0.0))
    b = sim.add_agent((3.0, 0.1), radius=0.4, max_speed=1.5)
    c = sim.addAgent((0.0, 3.0), 10, 10, 5, 5, 0.35, 1.2, (0.0, -0.5))
    assert (a, b, c) == (0, 1, 2)
    assert sim.num_agents == sim.get_num_agents() == sim.getNumAgents() == 3
    assert sim.agent_radius(b) == pytest.approx(0.4)
    assert sim.getAgentMaxSpeed(c) == pytest.approx(1.2)
    assert sim.getAgentVelocity(c) == (0.0, -0.5)
    # Off the agents' paths (ORCA has no global planning: an agent can stall behind an obstacle).
    assert sim.addObstacle([(1.5, 1.5), (2.5, 1.5), (2.5, 2.5), (1.5, 2.5)]) == 0
    sim.processObstacles()
    assert sim.getNumObstacleVertices() == 4
    goals = {a: (3.0, 0.0), b: (-3.0, 0.1), c: (0.0, -3.0)}
    for _ in range(120):
        for i, g in goals.items():
            p = sim.getAgentPosition(i)
            d = (g[0] - p[0], g[1] - p[1])
            n = math.hypot(*d)
            speed = sim.agent_max_speed(i)
            sim.setAgentPrefVelocity(i, d if n <= speed else (d[0] / n * speed, d[1] / n * speed))
        sim.doStep()
    for i, g in goals.items():
        assert math.dist(sim.agent_position(i), g) < 0.1
    assert sim.positions().shape == (3, 2)
    assert sim.velocities().dtype == np.float32
    assert isinstance(sim.getAgentPosition(0), tuple)
    assert sim.agent_orca_lines(0).shape[1] == 4
    assert sim.time_step == sim.getTimeStep() == 0.25


def test_float64_precision():
    sim = orca.Simulator(0.1, 5, 4, 2, 2, 0.2, 0.8, precision="float64")
    sim.add_agent((0.0, 0.0))
    sim.set_agent_pref_velocity(0, (1.0, 0.0))
    sim.do_step()
    assert sim.positions().dtype == np.float64
    assert sim.agent_position(0) == pytest.approx((0.08, 0.0))
    with pytest.raises(ValueError, match="precision"):
        orca.Simulator(0.1, 5, 4, 2, 2, 0.2, 0.8, precision="float16")


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("time_step", dict(time_step=0.0)),
        ("time_step", dict(time_step=-0.1)),
        ("time_step", dict(time_step=float("nan"))),
        ("neighbor_dist", dict(neighbor_dist=-1.0)),
        ("neighbor_dist", dict(neighbor_dist=float("inf"))),
        ("time_horizon", dict(time_horizon=0.0)),
        ("time_horizon_obst", dict(time_horizon_obst=0.0)),
        ("radius", dict(radius=-0.3)),
        ("max_speed", dict(max_speed=-1.0)),
        ("max_speed", dict(max_speed=float("nan"))),
        ("velocity", dict(velocity=(float("nan"), 0.0))),
    ],
)
def test_invalid_constructor_parameters_raise_value_error_naming_them(precision, name, kwargs):
    args = dict(time_step=0.25, neighbor_dist=10, max_neighbors=10, time_horizon=5,
                time_horizon_obst=5, radius=0.3, max_speed=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        orca.Simulator(**args, precision=precision)


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("position", dict(position=(float("nan"), 0.0))),
        ("position", dict(position=(0.0, float("-inf")))),
        ("velocity", dict(position=(0.0, 0.0), velocity=(float("inf"), 0.0))),
        ("radius", dict(position=(0.0, 0.0), radius=-1.0)),
        ("time_horizon", dict(position=(0.0, 0.0), time_horizon=0.0)),
        ("time_horizon_obst", dict(position=(0.0, 0.0), time_horizon_obst=-2.0)),
        ("neighbor_dist", dict(position=(0.0, 0.0), neighbor_dist=float("nan"))),
        ("max_speed", dict(position=(0.0, 0.0), max_speed=-0.1)),
    ],
)
def test_invalid_agent_parameters_raise_value_error_naming_them(name, kwargs):
    sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0)
    with pytest.raises(ValueError, match=name):
        sim.add_agent(**kwargs)
    assert sim.num_agents == 0


def test_invalid_states_and_indices():
    sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0)
    sim.add_agent((0.0, 0.0))
    nan = float("nan")
    with pytest.raises(ValueError, match="pref_velocity"):
        sim.set_agent_pref_velocity(0, (nan, 0.0))
    with pytest.raises(ValueError, match="position"):
        sim.set_agent_position(0, (0.0, math.inf))
    with pytest.raises(ValueError, match="velocity"):
        sim.setAgentVelocity(0, (nan, nan))
    with pytest.raises(ValueError, match="max_speed"):
        sim.set_agent_max_speed(0, -1.0)
    with pytest.raises(ValueError, match="radius"):
        sim.set_agent_radius(0, nan)
    with pytest.raises(ValueError, match="time_step"):
        sim.set_time_step(0.0)
    with pytest.raises(IndexError, match="agent index 1"):
        sim.agent_position(1)
    with pytest.raises(IndexError, match="agent index -1"):
        sim.getAgentPosition(-1)
    with pytest.raises(TypeError):
        sim.agent_position(0.5)
    with pytest.raises(ValueError, match="position should have 2 elements"):
        sim.add_agent((1.0, 2.0, 3.0))
    with pytest.raises(TypeError):
        sim.add_agent("ab")
    with pytest.raises(ValueError, match="vertices"):
        sim.add_obstacle([(0.0, 0.0)])
    with pytest.raises(ValueError, match=r"vertices\[1\]"):
        sim.add_obstacle([(0.0, 0.0), (nan, 1.0)])
    sim.process_obstacles()
    with pytest.raises(ValueError, match="process_obstacles"):
        sim.add_obstacle([(0.0, 0.0), (1.0, 0.0)])


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_batch_pref_velocities_check_shape_dtype_and_values(precision):
    sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0, precision=precision)
    for i in range(3):
        sim.add_agent((float(i), 0.0))
    for bad in [np.zeros((3,)), np.zeros((2, 2)), np.zeros((3, 3)), np.zeros((3, 2, 1))]:
        with pytest.raises(ValueError, match=r"pref_velocities.shape should be \(3, 2\)"):
            sim.set_pref_velocities(bad)
    with pytest.raises((TypeError, ValueError)):
        sim.set_pref_velocities(np.array([["a", "b"]] * 3))
    bad_values = np.zeros((3, 2))
    bad_values[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"pref_velocities\[2\]"):
        sim.set_pref_velocities(bad_values)
    assert sim.agent_pref_velocity(0) == (0.0, 0.0)
    # Any float dtype and non-contiguous views are accepted (converted).
    wide = np.arange(12, dtype=np.float64).reshape(3, 4) / 10
    sim.set_pref_velocities(wide[:, ::2])
    assert sim.agent_pref_velocity(2) == pytest.approx((0.8, 1.0))
    sim.set_pref_velocities(np.ones((3, 2), dtype=np.float16))
    assert sim.agent_pref_velocity(1) == (1.0, 1.0)


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_coincident_agents_stay_finite_and_separate(precision):
    sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0, precision=precision)
    for _ in range(4):
        sim.add_agent((1.0, 1.0))
    for _ in range(40):
        sim.set_pref_velocities(np.zeros((4, 2)))
        sim.do_step()
        assert np.all(np.isfinite(sim.positions()))
        assert np.all(np.isfinite(sim.velocities()))
    p = sim.positions()
    assert len({tuple(row) for row in p}) > 1


def test_dense_overlapping_crowd_stays_finite():
    rng = np.random.default_rng(5)
    sim = orca.Simulator(0.25, 2, 10, 5, 5, 0.3, 1.0)
    n = 200
    for p in rng.uniform(0, 2, size=(n, 2)):
        sim.add_agent(tuple(p))
    sim.add_obstacle([(0.5, 0.5), (0.5, 0.5), (1.5, 0.5), (1.0, 1.5)])  # duplicate vertex
    sim.process_obstacles()
    for _ in range(100):
        angles = rng.uniform(0, 2 * np.pi, size=n)
        sim.set_pref_velocities(np.stack([np.cos(angles), np.sin(angles)], axis=1))
        sim.do_step()
    v = sim.velocities()
    assert np.all(np.isfinite(sim.positions())) and np.all(np.isfinite(v))
    # Within max speed up to float32 rounding of the linear program.
    assert np.max(np.hypot(v[:, 0], v[:, 1])) <= 1.0 * (1 + 5e-3)


def test_clear_agents_restarts_ids_and_replays_identically():
    def episode(sim):
        angles = 2 * np.pi * np.arange(6) / 6
        starts = 4 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        for p in starts:
            sim.add_agent(tuple(p))
        for _ in range(30):
            d = -starts - sim.positions()  # towards the opposite point of the circle
            n = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1.0)
            sim.set_pref_velocities(d / n)
            sim.do_step()
        return sim.positions()

    fresh = episode(orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0))
    sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0)
    episode(sim)
    sim.clear_agents()
    assert sim.num_agents == 0
    np.testing.assert_array_equal(episode(sim), fresh)


def test_memory_stays_flat_over_many_resets():
    resource = pytest.importorskip("resource")
    sim = orca.Simulator(0.25, 10, 10, 5, 5, 0.3, 1.0)
    ones = np.ones((6, 2))

    def episode():
        sim.clear_agents()
        for i in range(6):
            sim.add_agent((float(i), 0.0))
        sim.set_pref_velocities(ones)
        sim.do_step()

    for _ in range(5000):
        episode()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(20000):
        episode()
    growth_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    # Under AddressSanitizer (scripts/sanitize.sh) freed memory sits in ASan's quarantine, so
    # RSS grows without a leak; there the episodes run for ASan's checks and LSan's ctest run
    # covers leaks.
    if os.environ.get("PAS_EXPECT_ASAN") != "1":
        assert growth_kb < 1024, f"peak RSS grew by {growth_kb} kB over 20000 resets"
