"""Fuzz of the pybind11 boundary: wrong dtypes, shapes, layouts and types never crash.

Kinds: fuzz tests with hypothesis. Every array-taking entry point of pas._core (BatchEnv.step,
set_buffers, Laser.scan, GridBuilder.*, OrcaSimulator*.set_pref_velocities / add_obstacle /
setters) gets arrays of random dtypes (bool, ints, float16/32/64, complex, object, str, bytes),
ranks 0-3, zero-size and non-contiguous views, and non-array objects. The only acceptable
outcomes (RELIABILITY.md, "bindings") are a result or TypeError / ValueError / IndexError /
OverflowError; a crash fails the whole session, and under scripts/sanitize.sh any out-of-bounds
access is a sanitizer report.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, strategies as st

from pas import _core

OK_ERRORS = (TypeError, ValueError, IndexError, OverflowError)
DTYPES = [np.bool_, np.int8, np.uint8, np.int32, np.int64, np.uint64, np.float16, np.float32,
          np.float64, np.complex64, object, "U3", "S2"]
SMALL_LASER = {"num_beams": 16}
SMALL_GRID = {"size": 8}


@st.composite
def arrays(draw):
    """Random array-likes: any dtype, rank 0-3, small dims, maybe a strided view."""
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return draw(st.sampled_from([None, 3, 2.5, "abc", b"xy", [], [[1, 2]], [1, "a"], {},
                                     (1.0, 2.0), [[1.0, 2.0, 3.0]], object()]))
    dtype = draw(st.sampled_from(DTYPES))
    shape = tuple(draw(st.lists(st.integers(0, 5), max_size=3)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    base = np.asarray(rng.normal(size=shape) * draw(st.sampled_from([1.0, 1e30])))
    if draw(st.booleans()):
        base.flat[: max(0, base.size // 3)] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    with np.errstate(all="ignore"):
        a = np.asarray(base.astype(dtype))
    if a.ndim >= 1 and a.shape[-1] > 1 and draw(st.booleans()):
        a = a[..., ::2]  # non-contiguous
    if a.ndim == 2 and draw(st.booleans()):
        a = a.T
    return a


def call(fn, *args):
    import warnings

    warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
    try:
        return fn(*args)
    except OK_ERRORS:
        return None


@given(a=arrays(), b=arrays())
def test_laser_and_grid_builder_inputs_fuzz_test(a, b):
    laser = _core.Laser(SMALL_LASER)
    grids = _core.GridBuilder(SMALL_GRID, SMALL_LASER)
    call(laser.scan, a, 0.0, b)
    call(laser.scan, (0.0, 0.0), 0.0, a, b)
    call(grids.observation_from_scan, (0.0, 0.0), 0.0, a, b)
    call(grids.observation_from_scan, a, 0.0, np.zeros(16, np.float32), b)
    call(grids.ground_truth, a, 0.0, b)
    call(grids.observation_analytic, (0.0, 0.0), 0.0, a)


@given(a=arrays(), precision=st.sampled_from(["F32", "F64"]))
def test_orca_simulator_inputs_fuzz_test(a, precision):
    sim = getattr(_core, "OrcaSimulator" + precision)(0.25)
    sim.add_agent((0.0, 0.0))
    sim.add_agent((1.0, 0.0))
    call(sim.set_pref_velocities, a)
    call(sim.add_obstacle, a)
    call(sim.add_agent, a)
    call(sim.set_agent_position, 0, a)
    call(sim.set_agent_velocity, 1, a)
    call(sim.set_agent_pref_velocity, 0, a)
    sim.do_step()
    assert np.all(np.isfinite(sim.positions()))


@pytest.fixture(scope="module")
def small_env():
    from pas.config import EnvConfig

    p = EnvConfig().core_params()
    p["laser"].update(SMALL_LASER)
    p["grid"].update(SMALL_GRID)
    core = _core.BatchEnv(2, p, 0, 2)
    return core


def good_buffers(core):
    """The required buffers of _core.BATCH_BUFFERS, uint8 grids."""
    dims = {"num_envs": core.num_envs, "obs_frames": core.obs_frames,
            "gt_frames": core.gt_frames, "size": core.grid_size, "state_dim": core.state_dim}
    return {name: np.zeros([dims[d] for d in shape], np.uint8 if dtype == "grid" else dtype)
            for name, dtype, shape, required in _core.BATCH_BUFFERS if required}


@given(a=arrays(), key=st.sampled_from([b[0] for b in _core.BATCH_BUFFERS] + ["bogus"]),
       grid_dtype=st.sampled_from(["uint8", "float16", "int7"]))
def test_batch_env_buffers_and_actions_fuzz_test(small_env, a, key, grid_dtype):
    core = small_env
    bufs = good_buffers(core)
    bufs[key] = a
    call(core.set_buffers, bufs, grid_dtype)
    call(core.set_buffers, good_buffers(core), "uint8")  # always restore valid buffers
    call(core.step, a)
    core.step(np.zeros((2, 2), np.float32))
    call(core.env_state, a)
    call(core.reset_env, a, 1)
    st_ = core.env_state(0)
    assert np.all(np.isfinite(st_["humans"]))


def test_set_buffers_keeps_arrays_alive_after_the_caller_drops_them(small_env):
    """The env owns references to its buffers: dropping ours and stepping writes no freed memory
    (a use-after-free here is an ASan report under scripts/sanitize.sh)."""
    import gc

    core = small_env
    core.set_buffers(good_buffers(core), "uint8")
    gc.collect()
    for _ in range(20):
        core.step(np.ones((2, 2), np.float32))
