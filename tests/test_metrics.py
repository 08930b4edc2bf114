"""Metrics: IS on hand-made grids with hand-computed values, a brute-force reference, SEs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pas.eval.metrics import (FREE, IS_KEYS, OCCUPIED, UNKNOWN, ISAccumulator, binomial_se, classify,
                         directed_distance, distance_to_mask, image_similarity, mask_similarity,
                         mean_se, ratio_se, summarize_episodes)


def brute_directed(a: np.ndarray, b: np.ndarray) -> float:
    """The obvious reference: for every a cell, the smallest |di| + |dj| to a b cell."""
    h, w = a.shape
    pa, pb = np.argwhere(a), np.argwhere(b)
    if len(pa) == 0 and len(pb) == 0:
        return 0.0
    if len(pa) == 0 or len(pb) == 0:
        return float(h + w)
    d = np.abs(pa[:, None, :] - pb[None, :, :]).sum(axis=2).min(axis=1)
    return float(d.mean())


# ---- hand-computed values -----------------------------------------------------------------------


def test_directed_distance_by_hand():
    a = np.zeros((5, 5), bool)
    b = np.zeros((5, 5), bool)
    a[0, 0] = True
    b[0, 1] = True   # 1 from a
    b[2, 3] = True   # 5 from a
    # d(a -> b): a's only cell is 1 from (0, 1). d(b -> a): (1 + 5) / 2 = 3.
    assert directed_distance(a, b) == 1.0
    assert directed_distance(b, a) == 3.0
    assert mask_similarity(a, b) == 4.0


def test_distance_is_manhattan_not_chessboard():
    a = np.zeros((4, 4), bool)
    b = np.zeros((4, 4), bool)
    a[0, 0] = True
    b[3, 3] = True
    assert directed_distance(a, b) == 6.0  # chessboard would say 3, Euclid 4.24


def test_distance_to_mask_values():
    m = np.zeros((3, 4), bool)
    m[1, 1] = True
    expected = np.array([[2, 1, 2, 3],
                         [1, 0, 1, 2],
                         [2, 1, 2, 3]])
    np.testing.assert_array_equal(distance_to_mask(m), expected)


def test_empty_masks():
    z = np.zeros((4, 6), bool)
    one = z.copy()
    one[1, 2] = True
    assert directed_distance(z, z) == 0.0
    assert mask_similarity(z, z) == 0.0
    # Exactly one empty: H + W in each direction (upstream's 200 on 100 x 100 grids).
    assert directed_distance(one, z) == 10.0
    assert directed_distance(z, one) == 10.0
    assert mask_similarity(one, z) == 20.0
    big = np.zeros((100, 100), bool)
    big[50, 50] = True
    assert mask_similarity(big, np.zeros_like(big)) == 400.0


def test_identical_and_subset_masks():
    rng = np.random.default_rng(1)
    a = rng.random((20, 30)) < 0.1
    assert mask_similarity(a, a) == 0.0
    sub = a & (rng.random(a.shape) < 0.5)
    sub[np.argwhere(a)[0][0], np.argwhere(a)[0][1]] = True
    assert directed_distance(sub, a) == 0.0
    assert directed_distance(a, sub) == pytest.approx(brute_directed(a, sub))


def test_batched_matches_brute_force_reference():
    rng = np.random.default_rng(0)
    a = rng.random((7, 23, 17)) < rng.uniform(0.0, 0.2, (7, 1, 1))
    b = rng.random((7, 23, 17)) < rng.uniform(0.0, 0.2, (7, 1, 1))
    a[0] = False           # one empty
    a[1] = b[1] = False    # both empty
    b[2] = a[2]            # identical
    got = mask_similarity(a, b)
    want = [brute_directed(x, y) + brute_directed(y, x) for x, y in zip(a, b)]
    np.testing.assert_allclose(got, want)
    np.testing.assert_allclose(directed_distance(a, b),
                               [brute_directed(x, y) for x, y in zip(a, b)])
    # Leading dimensions are kept.
    assert mask_similarity(a.reshape(7, 1, 23, 17), b.reshape(7, 1, 23, 17)).shape == (7, 1)


def test_image_similarity_by_hand():
    # estimate (codes): free, unknown, occupied / free, free, unknown
    est = np.array([[FREE, UNKNOWN, OCCUPIED],
                    [FREE, FREE, UNKNOWN]], np.uint8)
    gt = np.array([[FREE, FREE, OCCUPIED],
                   [FREE, FREE, FREE]], np.uint8)
    obs = np.array([[UNKNOWN, UNKNOWN, OCCUPIED],
                    [FREE, UNKNOWN, UNKNOWN]], np.uint8)
    r = image_similarity(est, gt, obs)
    assert set(r) == set(IS_KEYS)
    assert r["occupied"] == 0.0
    # free: est free (0,0),(1,0),(1,1) all free in gt -> 0; gt free (0,1) and (1,2) are 1 away.
    assert r["free"] == pytest.approx(2 / 5)
    # occluded (ours): est unknown {(0,1),(1,2)} vs obs unknown {(0,0),(0,1),(1,1),(1,2)}:
    # est -> obs 0; obs -> est: (0,0) 1, (1,1) 1, others 0 -> 2/4.
    assert r["occluded"] == pytest.approx(0.5)
    # upstream: G_t has no unknown cell -> 2 (H + W) = 10 on this 2 x 3 grid.
    assert r["occluded_upstream"] == 10.0
    assert r["occupied_free"] == pytest.approx(0.4)
    assert r["total"] == pytest.approx(0.9)
    assert r["total_upstream"] == pytest.approx(10.4)


def test_raw_observation_occluded_terms():
    """O_t scored against itself has a zero occluded term; upstream's is 400 whenever O_t has
    unknown cells (the degenerate case the docs explain)."""
    obs = np.full((100, 100), UNKNOWN, np.uint8)
    obs[40:60, 40:60] = FREE
    gt = np.zeros((100, 100), np.uint8)
    r = image_similarity(obs, gt, obs)
    assert r["occluded"] == 0.0
    assert r["occluded_upstream"] == 400.0
    assert r["occupied"] == 0.0  # no people anywhere


def test_person_missed_scores_400_on_occupied():
    gt = np.zeros((100, 100), np.uint8)
    gt[10:14, 10:14] = OCCUPIED
    est = np.zeros_like(gt)
    assert image_similarity(est, gt)["occupied"] == 400.0
    assert math.isnan(image_similarity(est, gt)["occluded"])  # no observation given


def test_decoded_estimates_are_thresholded():
    v = np.array([[0.0, 0.4, 0.41, 0.5, 0.59, 0.6, 1.0]], np.float32)
    np.testing.assert_array_equal(classify(v), [[FREE, FREE, UNKNOWN, UNKNOWN, UNKNOWN,
                                                 OCCUPIED, OCCUPIED]])
    np.testing.assert_array_equal(classify(v, (0.2, 0.8))[0, [1, 5]], [UNKNOWN, UNKNOWN])
    # Float {0, 0.5, 1} grids and uint8 codes give the same IS.
    codes = np.array([[0, 1, 2], [2, 0, 1]], np.uint8)
    gt = np.array([[0, 0, 2], [0, 0, 0]], np.uint8)
    a = image_similarity(codes, gt, codes)
    b = image_similarity(codes * np.float32(0.5), gt * np.float32(0.5), codes)
    assert all(a[k] == b[k] for k in IS_KEYS)
    with pytest.raises(ValueError, match="codes should be 0, 1 or 2"):
        classify(np.array([[3]], np.uint8))
    with pytest.raises(ValueError, match="thresholds"):
        classify(v, (0.7, 0.3))


def test_image_similarity_shape_errors():
    with pytest.raises(ValueError, match="shape"):
        image_similarity(np.zeros((4, 4), np.uint8), np.zeros((4, 5), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        mask_similarity(np.zeros((4, 4), bool), np.zeros((5, 4), bool))


# ---- standard errors and episode metrics --------------------------------------------------------


def test_binomial_se():
    assert binomial_se(0.5, 100) == pytest.approx(0.05)
    assert binomial_se(0.0, 10) == 0.0
    assert binomial_se(0.9, 500) == pytest.approx(math.sqrt(0.9 * 0.1 / 500))
    assert math.isnan(binomial_se(0.5, 0))


def test_mean_se():
    m, se = mean_se([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5
    assert se == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)  # 0.6455
    assert se == pytest.approx(0.6454972)
    m, se = mean_se([3.0])
    assert m == 3.0 and math.isnan(se)
    assert all(math.isnan(v) for v in mean_se([]))


def test_ratio_se_by_hand():
    # Equal cluster sizes reduce to the SE of the mean of y.
    r, se = ratio_se(np.array([1.0, 3.0]), np.array([1.0, 1.0]))
    assert r == 2.0 and se == pytest.approx(1.0)
    # y = (0, 2, 1), x = (10, 20, 10): R = 3 / 40; residuals (-0.75, 0.5, 0.25);
    # SE^2 = 3/2 * (0.5625 + 0.25 + 0.0625) / 1600.
    r, se = ratio_se(np.array([0.0, 2.0, 1.0]), np.array([10.0, 20.0, 10.0]))
    assert r == pytest.approx(0.075)
    assert se == pytest.approx(math.sqrt(1.5 * 0.875 / 1600))
    assert all(math.isnan(v) for v in ratio_se(np.zeros(0), np.zeros(0)))


def test_summarize_episodes_by_hand():
    codes = np.array([1, 1, 2, 3])       # success, success, collision, timeout
    length = np.array([10, 20, 5, 200])
    path = np.array([5.0, 7.0, 1.0, 30.0])
    disc = np.array([0, 2, 1, 10])
    swept = np.array([False, True, True, False])
    m = summarize_episodes(codes, length, path, disc, swept, time_step=0.25)
    assert m["episodes"] == 4
    assert m["success_rate"] == 0.5 and m["success_rate_se"] == pytest.approx(0.25)
    assert m["collision_rate"] == 0.25 and m["timeout_rate"] == 0.25
    assert m["collision_rate_se"] == pytest.approx(math.sqrt(0.25 * 0.75 / 4))
    # discomfort: 13 steps of 235 (the timeout counts its full length)
    assert m["discomfort_rate"] == pytest.approx(13 / 235)
    assert m["total_time"] == pytest.approx(235 * 0.25)
    # nav time over successes: 2.5 s and 5 s
    assert m["nav_time"] == pytest.approx(3.75)
    assert m["nav_time_se"] == pytest.approx(1.25)
    assert m["path_length"] == pytest.approx(6.0) and m["path_length_se"] == pytest.approx(1.0)
    assert m["swept_collision_rate"] == 0.5
    assert m["swept_only_rate"] == 0.25  # the success with a swept overlap
    assert (m["successes"], m["collisions"], m["timeouts"]) == (2, 1, 1)


def test_summarize_without_success_and_bad_codes():
    m = summarize_episodes(np.array([2, 3]), np.array([4, 200]), np.zeros(2), np.zeros(2),
                           np.zeros(2, bool), 0.25)
    assert m["success_rate"] == 0.0
    assert math.isnan(m["nav_time"]) and math.isnan(m["path_length"])
    with pytest.raises(ValueError, match="success, collision or timeout"):
        summarize_episodes(np.array([1, 4]), np.array([1, 1]), np.zeros(2), np.zeros(2),
                           np.zeros(2, bool), 0.25)
    with pytest.raises(ValueError, match="length.shape"):
        summarize_episodes(np.array([1]), np.array([1, 1]), np.zeros(1), np.zeros(1),
                           np.zeros(1, bool), 0.25)


def test_is_accumulator_is_step_weighted_and_clustered():
    acc = ISAccumulator(2, keys=("occupied",))
    # env 0: episode with steps 1, 3; env 1: episode with one step 8 (dropped), then 2.
    acc.add(np.array([0, 1]), {"occupied": np.array([1.0, 8.0])})
    acc.add(np.array([0]), {"occupied": np.array([3.0])})
    acc.finish(0)
    acc.finish(1, keep=False)
    acc.add(np.array([1]), {"occupied": np.array([2.0])})
    acc.finish(1)
    s = acc.summary("is_")
    assert s["is_steps"] == 3
    assert s["is_occupied"] == pytest.approx(2.0)  # (1 + 3 + 2) / 3
    assert s["is_occupied_se"] == pytest.approx(ratio_se(np.array([4.0, 2.0]),
                                                         np.array([2.0, 1.0]))[1])


def test_occluded_person_recall_by_hand():
    from pas.eval.metrics import RecallAccumulator, occluded_person_recall
    # codes: 0 free, 1 unknown, 2 occupied. Frame 0: three humans in G_t; O_t shows the first,
    # the second and third are hidden; the estimate marks one cell of the second and a false
    # cell. Frame 1: one hidden human the estimate misses.
    gt = np.zeros((2, 6, 6), np.uint8)
    gt[0, 0:2, 0:2] = 2
    gt[0, 4:6, 0:2] = 2
    gt[0, 0:2, 4:6] = 2
    gt[1, 3, 3] = 2
    obs = np.ones_like(gt)
    obs[0, 0, 0] = 2
    est = np.zeros(gt.shape, np.float32)
    est[0, 5, 1] = 0.9          # a cell of the second human
    est[0, 3, 3] = 0.7          # free in G_t: a false occupied cell
    est[0, 0, 5] = 0.5          # uncertain, not occupied: the third human is not found
    out = occluded_person_recall(est, gt, obs)
    assert out["humans"].tolist() == [3, 1]
    assert out["occluded"].tolist() == [2, 1]
    assert out["found"].tolist() == [1, 0]
    assert out["false_occupied"].tolist() == [1, 0]
    # diagonal neighbours are two humans (4-connected), and nothing connects across frames
    diag = np.zeros((2, 3, 3), np.uint8)
    diag[:, 0, 0] = diag[:, 1, 1] = 2
    assert occluded_person_recall(diag, diag, diag)["humans"].tolist() == [2, 2]

    acc = RecallAccumulator(2, cell_area=0.04)
    acc.add(np.array([0, 1]), out)
    acc.finish(0)
    acc.finish(1)
    s = acc.summary()
    assert s["occluded_recall"] == pytest.approx(1 / 3)
    assert s["occluded_humans_per_frame"] == pytest.approx(1.5)
    assert s["est_false_occupied_m2"] == pytest.approx(0.02)
    assert s["occluded_frames"] == 2 and np.isfinite(s["occluded_recall_se"])
