"""The compiled laser and grids against the NumPy reference in tests/reference.py."""

import numpy as np
import pytest

import reference as ref
from pas import _core

LASER = {"num_beams": 1440, "fov": 2 * np.pi, "range_min": 0.0, "range_max": 25.0}
GRID = {"size": 100, "resolution": 0.1, "fov_radius": 3.0, "heading_aligned": False}


def random_scene(rng, n=6):
    center = rng.uniform(-3, 3, 2)
    disks = np.column_stack([center + rng.uniform(-4, 4, (n, 2)), rng.uniform(0.3, 0.4, n)])
    return center, disks


@pytest.mark.parametrize("seed", range(20))
def test_laser_align(seed):
    rng = np.random.default_rng(seed)
    center, disks = random_scene(rng)
    heading = rng.uniform(-np.pi, np.pi)
    laser = _core.Laser(LASER)
    ranges, hits = laser.scan(center, heading, disks)
    want, want_hits = ref.laser_scan(center, heading, disks)
    finite = np.isfinite(want)
    assert np.array_equal(finite, np.isfinite(ranges))
    np.testing.assert_allclose(ranges[finite], want[finite], atol=1e-5)
    assert np.array_equal(hits, want_hits)


@pytest.mark.parametrize("seed", range(20))
def test_ground_truth_align(seed):
    rng = np.random.default_rng(100 + seed)
    center, disks = random_scene(rng)
    grids = _core.GridBuilder(GRID, LASER)
    assert np.array_equal(grids.ground_truth(center, 0.0, disks), ref.ground_truth(center, disks))


@pytest.mark.parametrize("seed", range(20))
def test_observation_from_scan_align(seed):
    rng = np.random.default_rng(200 + seed)
    center, disks = random_scene(rng)
    heading = 0.0 if seed % 2 else rng.uniform(-np.pi, np.pi)
    ranges, hits = _core.Laser(LASER).scan(center, heading, disks)
    detected = disks[[i for i in range(len(disks)) if np.any((hits == i) & (ranges < 3.0))]]
    grids = _core.GridBuilder(GRID, LASER)
    got = grids.observation_from_scan(center, heading, ranges, detected)
    want = ref.observation_from_scan(center, heading, ranges, detected)
    # Cells exactly on a beam boundary may round either way: allow a handful, never more.
    assert np.count_nonzero(got != want) <= 3


@pytest.mark.parametrize("seed", range(20))
def test_observation_analytic_align(seed):
    rng = np.random.default_rng(300 + seed)
    center, disks = random_scene(rng)
    grids = _core.GridBuilder(GRID, LASER)
    got, det = grids.observation_analytic(center, 0.0, disks)
    want, want_det = ref.observation_analytic(center, disks)
    assert np.array_equal(det, want_det)
    assert np.array_equal(got, want)


def test_partial_fov_align():
    laser = dict(LASER, fov=np.pi, num_beams=721)
    rng = np.random.default_rng(5)
    center, disks = random_scene(rng)
    ranges, hits = _core.Laser(laser).scan(center, 0.7, disks)
    want, _ = ref.laser_scan(center, 0.7, disks, num_beams=721, fov=np.pi)
    finite = np.isfinite(want)
    np.testing.assert_allclose(ranges[finite], want[finite], atol=1e-5)
    got = _core.GridBuilder(GRID, laser).observation_from_scan(center, 0.7, ranges, np.zeros((0, 3)))
    exp = ref.observation_from_scan(center, 0.7, ranges, np.zeros((0, 3)), fov=np.pi)
    assert np.count_nonzero(got != exp) <= 3
    assert np.count_nonzero(got == _core.CELL_FREE) > 500


def test_scan_and_analytic_agree_on_all_but_edge_cells():
    rng = np.random.default_rng(11)
    grids = _core.GridBuilder(GRID, LASER)
    laser = _core.Laser(LASER)
    diff = seen = 0
    for _ in range(50):
        center, disks = random_scene(rng)
        ranges, hits = laser.scan(center, 0.0, disks)
        det = disks[[i for i in range(len(disks)) if np.any((hits == i) & (ranges < 3.0))]]
        a = grids.observation_from_scan(center, 0.0, ranges, det)
        b, _ = grids.observation_analytic(center, 0.0, disks)
        diff += np.count_nonzero(a != b)
        seen += np.count_nonzero(b != _core.CELL_UNKNOWN)
    assert diff / seen < 0.01


@pytest.mark.parametrize("bad", [np.nan, -np.inf, -1.0, 30.0])
def test_invalid_readings_are_never_free(bad):
    laser = dict(LASER, range_min=0.15)
    grids = _core.GridBuilder(GRID, laser)
    out = grids.observation_from_scan((0, 0), 0.0, np.full(1440, bad, np.float32), np.zeros((0, 3)))
    assert np.all(out == _core.CELL_UNKNOWN)


def test_bad_inputs_raise_clear_errors():
    grids = _core.GridBuilder(GRID, LASER)
    with pytest.raises(ValueError, match="ranges.shape"):
        grids.observation_from_scan((0, 0), 0.0, np.zeros(10, np.float32), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="center"):
        grids.ground_truth((np.nan, 0), 0.0, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="disks"):
        grids.ground_truth((0, 0), 0.0, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="grid.resolution"):
        _core.GridBuilder(dict(GRID, resolution=0.0), LASER)
    with pytest.raises(ValueError, match="unknown parameter grid.sise"):
        _core.GridBuilder({"sise": 10}, LASER)
    with pytest.raises(ValueError, match="laser.num_beams"):
        _core.Laser(dict(LASER, num_beams=0))


def test_any_pose_is_safe():
    """Huge, tiny and far-away poses never write out of bounds (the sanitizer build checks)."""
    grids = _core.GridBuilder(GRID, LASER)
    laser = _core.Laser(LASER)
    for center in [(1e12, -1e12), (0, 0), (-1e-300, 1e300)]:
        disks = np.array([[center[0] + 0.1, center[1], 0.4], [1e15, 0, 1.0]])
        ranges, _ = laser.scan(center, 1e6, disks)
        grids.observation_from_scan(center, 1e6, ranges, disks)
        grids.ground_truth(center, 0.0, disks)
