"""Evaluation metrics: episode outcomes with standard errors; image similarity (IS) of grids.

Episode metrics (SPEC section 5, upstream notes 6.2), from per-episode totals:

- success / collision / timeout rate: fraction of episodes ending that way; binomial standard
  error sqrt(p (1 - p) / n).
- discomfort rate: time with 0 <= d_min < 0.25 m divided by the total time of all episodes
  (timeouts count their full 50 s), i.e. sum(discomfort steps) / sum(steps). Its standard error is
  the episode-clustered ratio-estimator error (steps of one episode are not independent).
- navigation time [s] (steps * dt) and path length [m], over successful episodes only; standard
  error of the mean std(ddof=1) / sqrt(n).
- swept collision rate: episodes in which robot and a human overlapped at any time during a step
  (continuous closest approach), which includes every end-of-step collision; ``swept_only`` counts
  the episodes that the end-of-step test missed.

Image similarity (upstream notes 6.3). Grids are class codes per cell: 0 free, 1 unknown (the
observation's 0.5, the estimate's uncertain band), 2 occupied -- the env's uint8 codes. For one
class c with masks A (estimate) and B (reference)::

    psi_c = d(A -> B) + d(B -> A)
    d(M1 -> M2) = mean over M1's cells of the 4-connected (Manhattan, cityblock) distance in cells
                  to the nearest M2 cell;  0 when both masks are empty;  H + W (200) when exactly
                  one of them is empty.

so psi_c is 400 when exactly one mask is empty. Lower is better; 0 means identical masks. Distances
come from ``scipy.ndimage.distance_transform_cdt`` with the taxicab metric, a whole batch in one
call (a structuring element that does not connect the batch axis).

The occluded class: the ground truth G_t has no unknown cells, so upstream's occluded term is 0 when
the estimate has no uncertain cell and 400 otherwise -- degenerate. :func:`image_similarity`
reports it as ``occluded_upstream`` (and ``total_upstream``, upstream's sum of three), and as our
``occluded`` term compares the estimate's uncertain cells with the truly unobserved region, the
cells unknown in the observation O_t. The headline for comparing methods is ``occupied_free``, the
sum of the two classes that are defined against G_t. See docs/evaluation.md.
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping

import numpy as np
from scipy import ndimage

__all__ = [
    "FREE",
    "UNKNOWN",
    "OCCUPIED",
    "IS_KEYS",
    "binomial_se",
    "mean_se",
    "ratio_se",
    "classify",
    "distance_to_mask",
    "directed_distance",
    "mask_similarity",
    "image_similarity",
    "ISAccumulator",
    "occluded_person_recall",
    "RecallAccumulator",
    "summarize_episodes",
]

FREE, UNKNOWN, OCCUPIED = 0, 1, 2  # the env's uint8 grid codes (value * 2)

# Keys of :func:`image_similarity`, in report order.
IS_KEYS = ("occupied", "free", "occluded", "occluded_upstream", "occupied_free", "total",
           "total_upstream")

# A 3-D structuring element that is the 4-connected cross in the last two axes and does not
# connect neighbouring images of a batch.
_CROSS_3D = np.zeros((3, 3, 3), bool)
_CROSS_3D[1] = ndimage.generate_binary_structure(2, 1)


# ---- standard errors ----------------------------------------------------------------------------


def binomial_se(p: float, n: int) -> float:
    """Standard error sqrt(p (1 - p) / n) of a rate p estimated from n trials (nan when n = 0)."""
    if n <= 0:
        return math.nan
    return math.sqrt(max(p * (1.0 - p), 0.0) / n)


def mean_se(x: Iterable[float]) -> tuple[float, float]:
    """(mean, standard error std(ddof=1) / sqrt(n)); nan where undefined (n < 1, n < 2)."""
    x = np.asarray(list(x) if not isinstance(x, np.ndarray) else x, np.float64)
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size))


def ratio_se(y: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """Ratio R = sum(y) / sum(x) over clusters and its linearised (cluster-robust) standard error.

    ``y[i]``, ``x[i]``: the totals of cluster i (e.g. discomfort steps and steps of episode i).
    SE^2 = n / (n - 1) * sum((y_i - R x_i)^2) / sum(x)^2, the usual ratio-estimator variance; it
    reduces to the binomial-like SE of a mean when every x_i = 1.
    """
    y = np.asarray(y, np.float64)
    x = np.asarray(x, np.float64)
    if y.shape != x.shape:
        raise ValueError(f"y.shape should be x.shape {x.shape}, got {y.shape}")
    sx = x.sum()
    if y.size == 0 or sx == 0:
        return math.nan, math.nan
    r = float(y.sum() / sx)
    if y.size < 2:
        return r, math.nan
    n = y.size
    var = n / (n - 1) * float(np.sum((y - r * x) ** 2)) / sx**2
    return r, math.sqrt(var)


# ---- image similarity ---------------------------------------------------------------------------


def classify(grid: np.ndarray, thresholds: tuple[float, float] = (0.4, 0.6)) -> np.ndarray:
    """Class codes (uint8: 0 free, 1 unknown, 2 occupied) of a grid.

    uint8 input is taken as the env's codes already and returned as is. Float input (values in
    [0, 1], e.g. a decoded estimate or {0, 0.5, 1} grids): <= lo free, >= hi occupied, otherwise
    unknown (upstream: 0.4 / 0.6).
    """
    grid = np.asarray(grid)
    if grid.dtype == np.uint8:
        if grid.size and grid.max() > OCCUPIED:
            raise ValueError(f"uint8 grid codes should be 0, 1 or 2, got {int(grid.max())}")
        return grid
    lo, hi = thresholds
    if not 0.0 <= lo <= hi <= 1.0:
        raise ValueError(f"thresholds should be 0 <= lo <= hi <= 1, got {thresholds}")
    v = grid.astype(np.float32, copy=False)
    out = np.full(v.shape, UNKNOWN, np.uint8)
    out[v <= lo] = FREE
    out[v >= hi] = OCCUPIED
    return out


def _as_batch(mask: np.ndarray) -> np.ndarray:
    mask = np.asarray(mask, bool)
    if mask.ndim < 2:
        raise ValueError(f"mask.ndim should be >= 2 (..., H, W), got {mask.ndim}")
    return mask.reshape((-1,) + mask.shape[-2:])


def distance_to_mask(mask: np.ndarray) -> np.ndarray:
    """Manhattan (4-connected) distance in cells from every cell to the nearest True cell.

    mask: (..., H, W) bool. Returns int32 of the same shape; -1 in images whose mask is empty.
    """
    m = _as_batch(mask)
    d = ndimage.distance_transform_cdt(~m, metric=_CROSS_3D)
    return d.reshape(np.shape(mask))


def directed_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """d(a -> b) per image: mean over a's cells of the Manhattan distance to the nearest b cell.

    a, b: (..., H, W) bool of the same shape. Returns float64 (...,): 0 when both masks are empty,
    H + W when exactly one is empty.
    """
    a2, b2 = _pair(a, b)
    return _similarities([(a2, b2)], directed=True)[0].reshape(np.shape(a)[:-2])


def mask_similarity(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """psi = d(a -> b) + d(b -> a) per image of (..., H, W) bool masks (0 .. 2 (H + W))."""
    a2, b2 = _pair(a, b)
    return _similarities([(a2, b2)])[0].reshape(np.shape(a)[:-2])


def _pair(a, b) -> tuple[np.ndarray, np.ndarray]:
    if np.shape(a) != np.shape(b):
        raise ValueError(f"b.shape should be a.shape {np.shape(a)}, got {np.shape(b)}")
    return _as_batch(a), _as_batch(b)


def _similarities(pairs: list[tuple[np.ndarray, np.ndarray]],
                  directed: bool = False) -> list[np.ndarray]:
    """psi (or d(a -> b) when ``directed``) for pairs of (N, H, W) masks, with one distance
    transform call for all of them. A transform is skipped where it cannot matter: d(a -> b) = 0
    without one when a is a subset of b (e.g. the detected people of O_t within G_t)."""
    jobs = []  # (pair index, source mask, target mask) of each direction
    for p, (a, b) in enumerate(pairs):
        jobs.append((p, a, b))
        if not directed:
            jobs.append((p, b, a))
    counts: dict[int, np.ndarray] = {}  # cells per image of each mask, counted once

    def count(m: np.ndarray) -> np.ndarray:
        if id(m) not in counts:
            counts[id(m)] = np.count_nonzero(m.reshape(m.shape[0], -1), axis=1)
        return counts[id(m)]

    targets, plans = [], []
    for p, src, dst in jobs:
        n, h, w = src.shape
        n_src, n_dst = count(src), count(dst)
        d = np.where((n_src == 0) & (n_dst == 0), 0.0, float(h + w))
        both = (n_src > 0) & (n_dst > 0)
        d[both] = 0.0
        # Only cells of src outside dst have a positive distance.
        need = both.copy()
        if need.any():
            need[need] = (src[need] > dst[need]).reshape(int(need.sum()), -1).any(axis=1)
        if need.any():
            targets.append(dst[need])
        plans.append((p, src, d, need, n_src))
    dist = distance_to_mask(np.concatenate(targets)) if targets else None
    out = [np.zeros(a.shape[0]) for a, _ in pairs]
    k = 0
    for p, src, d, need, n_src in plans:
        m = int(need.sum())
        if m:
            sums = (dist[k:k + m] * src[need]).reshape(m, -1).sum(axis=1, dtype=np.int64)
            d[need] = sums / n_src[need]
            k += m
        out[p] += d
    return out


def image_similarity(estimate: np.ndarray, ground_truth: np.ndarray,
                     observation: np.ndarray | None = None,
                     thresholds: tuple[float, float] = (0.4, 0.6)) -> dict[str, np.ndarray]:
    """IS of an estimated grid against the ground truth G_t, per image; lower is better.

    estimate: (..., H, W) uint8 codes or float values in [0, 1] (thresholded, see :func:`classify`).
    ground_truth: (..., H, W) G_t, uint8 codes or float {0, 1}.
    observation: (..., H, W) O_t (codes or values) whose unknown cells are the reference of our
        ``occluded`` term; without it the estimate's own unknown cells are not compared
        (``occluded`` and ``total`` are nan).
    Returns float64 arrays of shape (...,) under :data:`IS_KEYS`: ``occupied``, ``free``,
    ``occluded`` (estimate unknown vs O_t unknown), ``occluded_upstream`` (estimate unknown vs G_t
    unknown, i.e. 0 or 400), ``occupied_free``, ``total`` (= occupied_free + occluded) and
    ``total_upstream`` (= occupied_free + occluded_upstream).
    """
    est = classify(estimate, thresholds)
    gt = classify(ground_truth, thresholds)
    if est.shape != gt.shape:
        raise ValueError(f"ground_truth.shape should be estimate.shape {est.shape}, got {gt.shape}")
    pairs = [(est == OCCUPIED, gt == OCCUPIED), (est == FREE, gt == FREE),
             (est == UNKNOWN, gt == UNKNOWN)]
    if observation is not None:
        obs = classify(observation, thresholds)
        if obs.shape != est.shape:
            raise ValueError(f"observation.shape should be estimate.shape {est.shape}, "
                             f"got {obs.shape}")
        pairs.append((est == UNKNOWN, obs == UNKNOWN))
    shape = est.shape[:-2]
    psi = [v.reshape(shape) for v in _similarities([(_as_batch(a), _as_batch(b))
                                                     for a, b in pairs])]
    out = {"occupied": psi[0], "free": psi[1], "occluded_upstream": psi[2],
           "occluded": psi[3] if observation is not None else np.full(shape, np.nan)}
    out["occupied_free"] = out["occupied"] + out["free"]
    out["total"] = out["occupied_free"] + out["occluded"]
    out["total_upstream"] = out["occupied_free"] + out["occluded_upstream"]
    return {k: out[k] for k in IS_KEYS}


def occluded_person_recall(estimate: np.ndarray, ground_truth: np.ndarray,
                           observation: np.ndarray,
                           thresholds: tuple[float, float] = (0.4, 0.6)) -> dict[str, np.ndarray]:
    """Per frame: the humans of G_t that O_t does not show, and how many the estimate finds.

    A human is a 4-connected blob of occupied cells of G_t (two humans whose discs touch in the
    grid count as one). O_t shows it when at least one of its cells is occupied in O_t; otherwise
    it is occluded (hidden behind someone, or outside the field of view). The estimate finds an
    occluded human when at least one of its cells is occupied in the estimate (>= the upper
    threshold). ``false_occupied`` counts the estimate's occupied cells that are free in G_t.

    estimate, ground_truth, observation: (N, H, W) codes or values, as :func:`image_similarity`.
    Returns int64 arrays (N,): ``humans``, ``occluded``, ``found``, ``false_occupied`` (cells).
    """
    est = classify(estimate, thresholds) == OCCUPIED
    gt = classify(ground_truth, thresholds) == OCCUPIED
    obs = classify(observation, thresholds) == OCCUPIED
    if not (est.shape == gt.shape == obs.shape) or est.ndim != 3:
        raise ValueError(f"expected three (N, H, W) grids of one shape, got {est.shape}, "
                         f"{gt.shape}, {obs.shape}")
    cross = np.zeros((3, 3, 3), bool)  # 4-connected within a frame, never across frames
    cross[1] = ndimage.generate_binary_structure(2, 1)
    labels, count = ndimage.label(gt, structure=cross)
    frame = np.zeros(count + 1, np.int64)
    where = np.nonzero(labels)
    frame[labels[where]] = where[0]
    shown = np.zeros(count + 1, bool)
    shown[labels[obs & gt]] = True
    hit = np.zeros(count + 1, bool)
    hit[labels[est & gt]] = True
    n = est.shape[0]
    blobs = frame[1:]
    hidden = ~shown[1:]
    return {"humans": np.bincount(blobs, minlength=n),
            "occluded": np.bincount(blobs[hidden], minlength=n),
            "found": np.bincount(blobs[hidden & hit[1:]], minlength=n),
            "false_occupied": (est & ~gt).sum(axis=(1, 2))}


class RecallAccumulator:
    """Per-episode totals of :func:`occluded_person_recall`; ``summary`` gives the recall
    (found / occluded over all scored frames), the occluded humans per frame and the estimate's
    false-occupied area per frame [m^2], each with its episode-clustered SE (:func:`ratio_se`).
    Same ``add`` / ``finish`` as :class:`ISAccumulator`."""

    KEYS = ("occluded", "found", "false_occupied")

    def __init__(self, num_envs: int, cell_area: float):
        self.cell_area = float(cell_area)
        self._acc = ISAccumulator(num_envs, self.KEYS)

    def add(self, env_ids: np.ndarray, values: Mapping[str, np.ndarray]) -> None:
        self._acc.add(env_ids, values)

    def finish(self, i: int, keep: bool = True) -> None:
        self._acc.finish(i, keep)

    @property
    def steps(self) -> int:
        return self._acc.steps

    def summary(self, prefix: str = "occluded_") -> dict[str, float]:
        ep, frames = self._acc.episode_totals()
        recall, recall_se = ratio_se(ep["found"], ep["occluded"])
        per_frame, per_frame_se = ratio_se(ep["occluded"], frames)
        area, area_se = ratio_se(ep["false_occupied"] * self.cell_area, frames)
        return {f"{prefix}recall": recall, f"{prefix}recall_se": recall_se,
                f"{prefix}humans_per_frame": per_frame, f"{prefix}humans_per_frame_se":
                per_frame_se, "est_false_occupied_m2": area, "est_false_occupied_m2_se": area_se,
                f"{prefix}frames": self.steps}


class ISAccumulator:
    """Per-episode sums of IS values; reports the step-weighted mean (as upstream) and its SE.

    ``add(env_ids, values)`` adds one step of the envs ``env_ids``; ``finish(i)`` closes env i's
    episode (kept when ``keep``); ``summary(prefix)`` gives ``{prefix}{key}`` and
    ``{prefix}{key}_se`` for every key, the SE clustered by episode (:func:`ratio_se`).
    """

    def __init__(self, num_envs: int, keys: tuple[str, ...] = IS_KEYS):
        self.keys = keys
        self._sum = {k: np.zeros(num_envs) for k in keys}
        self._count = np.zeros(num_envs, np.int64)
        self._episodes: dict[str, list[float]] = {k: [] for k in keys}
        self._episode_counts: list[int] = []

    def add(self, env_ids: np.ndarray, values: Mapping[str, np.ndarray]) -> None:
        for k in self.keys:
            np.add.at(self._sum[k], env_ids, values[k])
        np.add.at(self._count, env_ids, 1)

    def finish(self, i: int, keep: bool = True) -> None:
        if keep:
            for k in self.keys:
                self._episodes[k].append(float(self._sum[k][i]))
            self._episode_counts.append(int(self._count[i]))
        for k in self.keys:
            self._sum[k][i] = 0.0
        self._count[i] = 0

    @property
    def steps(self) -> int:
        return int(sum(self._episode_counts))

    def episode_totals(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """({key: per-episode sums}, per-episode step counts) of the kept episodes."""
        return ({k: np.asarray(self._episodes[k], np.float64) for k in self.keys},
                np.asarray(self._episode_counts, np.float64))

    def summary(self, prefix: str = "is_") -> dict[str, float]:
        out: dict[str, float] = {}
        sums, counts = self.episode_totals()
        for k in self.keys:
            mean, se = ratio_se(sums[k], counts)
            out[f"{prefix}{k}"] = mean
            out[f"{prefix}{k}_se"] = se
        out[f"{prefix}steps"] = self.steps
        return out


# ---- episode metrics ----------------------------------------------------------------------------


def summarize_episodes(outcome: np.ndarray, length: np.ndarray, path_length: np.ndarray,
                       discomfort_steps: np.ndarray, swept_collision: np.ndarray,
                       time_step: float, success_code: int = 1, collision_code: int = 2,
                       timeout_code: int = 3) -> dict[str, float]:
    """The episode metrics of SPEC section 5 from per-episode arrays (n,).

    outcome: final info code of each episode (``pas._core.INFO_*``); length: steps;
    path_length [m]; discomfort_steps: steps with 0 <= d_min < discomfort distance;
    swept_collision: overlap at any time of the episode; time_step [s].
    Rates are fractions in [0, 1]; nav_time [s] and path_length [m] are means over successful
    episodes (nan without any). Every value has its ``*_se``; nan where undefined.
    """
    outcome = np.asarray(outcome)
    n = int(outcome.size)
    arrays = dict(length=length, path_length=path_length, discomfort_steps=discomfort_steps,
                  swept_collision=swept_collision)
    for name, a in arrays.items():
        if np.shape(a) != (n,):
            raise ValueError(f"{name}.shape should be ({n},), got {np.shape(a)}")
    length = np.asarray(length, np.float64)
    success = outcome == success_code
    collision = outcome == collision_code
    timeout = outcome == timeout_code
    swept = np.asarray(swept_collision, bool)
    unknown = ~(success | collision | timeout)
    if unknown.any():
        raise ValueError(f"episode outcomes must be success, collision or timeout codes, got "
                         f"{sorted(set(outcome[unknown].tolist()))}")
    out: dict[str, float] = {"episodes": n}
    for name, m in (("success", success), ("collision", collision), ("timeout", timeout),
                    ("swept_collision", swept), ("swept_only", swept & ~collision)):
        p = float(m.mean()) if n else math.nan
        out[f"{name}_rate"] = p
        out[f"{name}_rate_se"] = binomial_se(p, n)
    out["discomfort_rate"], out["discomfort_rate_se"] = ratio_se(
        np.asarray(discomfort_steps, np.float64), length)
    out["nav_time"], out["nav_time_se"] = mean_se(length[success] * time_step)
    path_length = np.asarray(path_length, np.float64)
    out["path_length"], out["path_length_se"] = mean_se(path_length[success])
    out["total_time"] = float(length.sum() * time_step)
    out["successes"] = int(success.sum())
    out["collisions"] = int(collision.sum())
    out["timeouts"] = int(timeout.sum())
    out["swept_collisions"] = int(swept.sum())
    return out
