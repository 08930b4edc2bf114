"""Fuzz of the LaserScan -> occupancy grid conversion (GridBuilder.observation_from_scan).

Kinds: fuzz tests with hypothesis (random laser and grid parameters at the edges of their
ranges, random scans full of NaN, +-inf, negatives, subnormals and huge values, random poses from
subnormal to 1e300, detections of any radius) and a plain-NumPy fuzz loop that compares the
compiled builder with the slow reference in tests/reference.py.

Properties (RELIABILITY.md, "laser and grids"):
  * output is (size, size) uint8 with codes in {free, unknown, occupied}, for any input;
  * REP-117: NaN, -inf and every reading outside [range_min, range_max] give exactly the grid that
    "no reading" gives (they are all discarded); NaN is never free;
  * the fast path agrees with the NumPy reference on all but a few beam-boundary cells;
  * no out-of-bounds write for any pose (checked by ASan in scripts/sanitize.sh).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from hypothesis import given, strategies as st

import reference as ref
from helpers import scale
from pas import _core

FREE, UNKNOWN, OCCUPIED = _core.CELL_FREE, _core.CELL_UNKNOWN, _core.CELL_OCCUPIED
CODES = np.array([FREE, UNKNOWN, OCCUPIED], np.uint8)
TWO_PI = 2 * math.pi

# Readings that must all count as "no information" for a laser with range [0.2, 20].
SPECIAL = [math.nan, -math.inf, -1.0, -0.0, 0.0, 0.1999, 20.0001, 1e30, 3.4e38, -1e-45, 1e-45]

finite_pose = st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False)
small_pose = st.floats(-50, 50, allow_nan=False)


@st.composite
def builders(draw):
    full = draw(st.booleans())
    num_beams = draw(st.sampled_from([1, 2, 3, 7, 360, 720, 1440, 2000])) if full else \
        draw(st.sampled_from([2, 3, 7, 360, 721]))
    fov = TWO_PI if full else draw(st.sampled_from([1e-3, 0.5, math.pi, 6.0, TWO_PI - 1e-3]))
    range_min = draw(st.sampled_from([0.0, 0.0, 0.2, 2.9, 5.0]))
    range_max = range_min + draw(st.sampled_from([1e-6, 0.5, 2.0, 3.0, 25.0, 1e6]))
    laser = {"num_beams": num_beams, "fov": fov, "range_min": range_min, "range_max": range_max}
    grid = {"size": draw(st.sampled_from([8, 9, 33, 100])),
            "resolution": draw(st.sampled_from([1e-3, 0.05, 0.1, 0.37, 5.0])),
            "fov_radius": draw(st.sampled_from([0.0, 0.05, 1.0, 3.0, 1e4])),
            "heading_aligned": draw(st.booleans())}
    return laser, grid


POOL = np.array(SPECIAL + [math.inf, 3.0, 2.5, 1e-3, -3.4e38], np.float32)


def random_scan(rng, n, bad_fraction):
    """n readings: uniform in [0, 6) m, a `bad_fraction` of them drawn from POOL (NaN, inf...)."""
    ranges = rng.uniform(0, 6, n).astype(np.float32)
    bad = rng.random(n) < bad_fraction
    ranges[bad] = rng.choice(POOL, int(bad.sum()))
    return ranges


def check_grid(out, size):
    assert out.dtype == np.uint8 and out.shape == (size, size)
    assert np.isin(out, CODES).all()


@given(params=builders(), data=st.data())
def test_any_scan_any_pose_gives_a_valid_grid_fuzz_test(params, data):
    laser, grid = params
    g = _core.GridBuilder(grid, laser)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    ranges = random_scan(rng, laser["num_beams"], data.draw(st.sampled_from([0.0, 0.3, 1.0])))
    center = (data.draw(st.one_of(finite_pose, small_pose)), data.draw(st.one_of(finite_pose, small_pose)))
    heading = data.draw(st.one_of(finite_pose, small_pose))
    ndet = data.draw(st.integers(0, 4))
    dets = np.array([[center[0] + data.draw(st.floats(-20, 20)),
                      center[1] + data.draw(st.floats(-20, 20)),
                      data.draw(st.sampled_from([0.0, 1e-300, 0.3, 7.0, 1e6]))]
                     for _ in range(ndet)]).reshape(-1, 3)
    out = g.observation_from_scan(center, heading, ranges, dets)
    check_grid(out, grid["size"])
    # Discarded readings: NaN, -inf and anything outside [range_min, range_max] equal "none".
    lo, hi = np.float32(laser["range_min"]), np.float32(laser["range_max"])
    invalid = np.isnan(ranges) | (ranges == -np.inf) | (
        np.isfinite(ranges) & ((ranges < lo) | (ranges > hi)))
    same = ranges.copy()
    same[invalid] = np.nan
    assert np.array_equal(g.observation_from_scan(center, heading, same, dets), out)
    # Nothing is free when every reading is discarded (or NaN).
    nothing = np.full_like(ranges, np.nan)
    none = g.observation_from_scan(center, heading, nothing, dets)
    assert not np.any(none == FREE)
    # Detections only add occupied cells, never free ones.
    without = g.observation_from_scan(center, heading, ranges, np.zeros((0, 3)))
    assert np.all((out == without) | (out == OCCUPIED))


@given(params=builders(), seed=st.integers(0, 2**32 - 1))
def test_ground_truth_and_analytic_any_pose_fuzz_test(params, seed):
    laser, grid = params
    g = _core.GridBuilder(grid, laser)
    rng = np.random.default_rng(seed)
    center = rng.choice([1.0, 1e-300, 1e6, 1e300]) * rng.uniform(-1, 1, 2)
    disks = np.column_stack([center + rng.uniform(-10, 10, (5, 2)),
                             rng.choice([0.0, 0.3, 5.0, 1e8], 5)])
    heading = float(rng.choice([0.0, 1e-9, 3.0, 1e6, 1e300]))
    check_grid(g.ground_truth(center, heading, disks), grid["size"])
    out, det = g.observation_analytic(center, heading, disks)
    check_grid(out, grid["size"])
    assert det.shape == (5,) and np.isin(det, [0, 1]).all()


def test_scan_conversion_matches_reference_fuzz_test():
    """Random REP-117 scans (a third of the beams NaN/inf/out of range) against the reference."""
    rng = np.random.default_rng(11)
    n_iter = scale(150, 5000)
    worst = 0
    for it in range(n_iter):
        full = it % 3 != 0
        num_beams = int(rng.choice([90, 360, 1440])) if full else int(rng.choice([91, 721]))
        fov = TWO_PI if full else float(rng.uniform(0.5, 6.2))
        range_min = float(rng.choice([0.0, 0.15]))
        range_max = float(rng.choice([2.5, 25.0]))
        laser = {"num_beams": num_beams, "fov": fov, "range_min": range_min, "range_max": range_max}
        grid = {"size": 60, "resolution": 0.1, "fov_radius": 3.0, "heading_aligned": False}
        g = _core.GridBuilder(grid, laser)
        ranges = rng.uniform(0, 4, num_beams).astype(np.float32)
        bad = rng.random(num_beams) < 0.33
        ranges[bad] = rng.choice(np.array([np.nan, np.inf, -np.inf, -1.0, 0.1, 30.0, 1e38],
                                          np.float32), bad.sum())
        center = rng.uniform(-5, 5, 2)
        heading = float(rng.uniform(-4, 4))
        dets = np.column_stack([center + rng.uniform(-3, 3, (2, 2)), rng.uniform(0.2, 0.5, 2)])
        got = g.observation_from_scan(center, heading, ranges, dets)
        want = ref.observation_from_scan(center, heading, ranges, dets, fov_radius=3.0, fov=fov,
                                         range_min=range_min, range_max=range_max, size=60,
                                         resolution=0.1)
        diff = int(np.count_nonzero(got != want))
        worst = max(worst, diff)
        # Beam-boundary cells may round either way (the core compares in float32).
        assert diff <= 6, f"iteration {it}: {diff} cells differ from the reference"
        # NaN never frees a cell: every free cell of `got` is free in the reference too, which
        # treats NaN as unseen by construction.
        assert not np.any((got == FREE) & (want == UNKNOWN) & _nan_cells(ranges, heading, fov))


def _nan_cells(ranges, heading, fov):
    """Cells of the 60 x 60 grid whose beam reads NaN (same beam assignment as the reference)."""
    x, y = ref.cell_centres(60, 0.1)
    n = len(ranges)
    _, a0, inc = ref.beam_angles(n, fov)
    bearing = a0 + np.mod(np.arctan2(y, x) - heading - a0, TWO_PI)
    k = np.floor((bearing - a0) / inc + 0.5).astype(int)
    k = k % n if fov >= TWO_PI - 1e-12 else np.clip(k, 0, n - 1)
    return np.isnan(ranges[k])


def test_malformed_scans_raise_value_error():
    g = _core.GridBuilder({"size": 16}, {"num_beams": 8})
    for bad in [np.zeros(7, np.float32), np.zeros(9), np.zeros((2, 8)), np.zeros((8, 1)),
                np.zeros(0), [], "abc", None, np.array(["x"] * 8), np.zeros(8, complex)[:0]]:
        with pytest.raises((TypeError, ValueError)):
            g.observation_from_scan((0, 0), 0.0, bad, np.zeros((0, 3)))
    for center in [(np.nan, 0), (0, np.inf), (0,), (0, 0, 0)]:
        with pytest.raises(ValueError):
            g.observation_from_scan(center, 0.0, np.zeros(8, np.float32), np.zeros((0, 3)))
    for heading in [np.nan, np.inf, -np.inf]:
        with pytest.raises(ValueError, match="heading"):
            g.observation_from_scan((0, 0), heading, np.zeros(8, np.float32), np.zeros((0, 3)))
    for dets in [[[0, 0, -1]], [[np.nan, 0, 1]], [[0, 0, np.inf]], np.zeros((1, 2))]:
        with pytest.raises(ValueError, match="detections"):
            g.observation_from_scan((0, 0), 0.0, np.zeros(8, np.float32), np.array(dets, float))


def test_many_scans_are_fast_and_flat():
    """Throughput and memory of the conversion at the robot's size (1440 beams, 100 x 100)."""
    from helpers import peak_rss_kb

    g = _core.GridBuilder({}, {})
    rng = np.random.default_rng(0)
    scans = rng.uniform(0, 30, (64, 1440)).astype(np.float32)
    scans[rng.random(scans.shape) < 0.2] = np.nan
    empty = np.zeros((0, 3))
    for k in range(200):
        g.observation_from_scan((0.0, 0.0), 0.01 * k, scans[k % 64], empty)
    before = peak_rss_kb()
    n = scale(3000, 100000)
    t0 = time.perf_counter()
    for k in range(n):
        g.observation_from_scan((0.0, 0.0), 0.01 * k, scans[k % 64], empty)
    dt = time.perf_counter() - t0
    growth = peak_rss_kb() - before
    print(f"{n} scans: {dt / n * 1e6:.1f} us per scan, peak RSS +{growth} kB")
    if os.environ.get("PAS_EXPECT_ASAN") != "1":
        # Under AddressSanitizer (scripts/sanitize.sh) freed blocks wait in its quarantine (256 MB
        # by default) instead of being reused, so the peak grows with the 10 kB grid each scan
        # returns: there the loop checks memory errors, and the normal build checks flatness.
        assert growth < 16 * 1024


def test_huge_disk_around_the_robot_is_painted_whole_regression():
    """A 1e10 m disk overflowed the int cell range (UB); it painted nothing on x86."""
    g = _core.GridBuilder({}, {})
    assert np.all(g.ground_truth((0.0, 0.0), 0.0, [[0.0, 0.0, 1e10]]) == OCCUPIED)
    out = g.observation_from_scan((0.0, 0.0), 0.0, np.full(1440, np.nan, np.float32),
                                  np.array([[3.0, 0.0, 1e10]]))
    assert np.all(out == OCCUPIED)


def test_readings_below_range_min_beyond_the_horizon_are_discarded_regression():
    """A reading under range_min is invalid even when it lies beyond fov_radius (the two-pass
    fast path once took such beams as seeing their whole sector)."""
    g = _core.GridBuilder({"fov_radius": 3.0}, {"range_min": 5.0, "range_max": 25.0})
    out = g.observation_from_scan((0.0, 0.0), 0.0, np.full(1440, 4.0, np.float32), np.zeros((0, 3)))
    assert np.all(out == UNKNOWN)
