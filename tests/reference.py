"""A slow, obvious NumPy reference of the laser and both grids (SPEC section 3).

Written for clarity, not speed: the compiled core is tested against it on random scenes.
"""

import numpy as np

FREE, UNKNOWN, OCCUPIED = 0, 1, 2


def beam_angles(num_beams, fov):
    """Beam angles in the sensor frame (REP-117: angle_min + k * angle_increment)."""
    if fov >= 2 * np.pi - 1e-12:
        inc = 2 * np.pi / num_beams
        return -np.pi + inc * np.arange(num_beams), -np.pi, inc
    inc = fov / (num_beams - 1) if num_beams > 1 else 0.0
    return -fov / 2 + inc * np.arange(num_beams), -fov / 2, inc


def laser_scan(origin, heading, disks, num_beams=1440, fov=2 * np.pi, range_max=25.0):
    """Ranges of a scan against disks (rows x, y, r): nearest ray-circle intersection per beam."""
    angles, _, _ = beam_angles(num_beams, fov)
    world = angles + heading
    u = np.stack([np.cos(world), np.sin(world)], axis=1)  # (B, 2)
    ranges = np.full(num_beams, np.inf)
    hits = np.full(num_beams, -1)
    for i, (x, y, r) in enumerate(np.asarray(disks, float).reshape(-1, 3)):
        c = np.array([x, y]) - np.asarray(origin, float)
        if c @ c <= r * r:
            return np.zeros(num_beams), np.full(num_beams, i)
        proj = u @ c
        perp2 = c @ c - proj ** 2
        disc = r * r - perp2
        ok = (proj > 0) & (disc >= 0)
        t = np.where(ok, proj - np.sqrt(np.maximum(disc, 0)), np.inf)
        closer = t < ranges
        ranges[closer] = t[closer]
        hits[closer] = i
    ranges[ranges > range_max] = np.inf
    return ranges, hits


def cell_centres(size=100, resolution=0.1):
    """Offsets (x, y) of cell centres from the robot, arrays (size, size) indexed [row=y, col=x]."""
    half = size * resolution / 2
    c = -half + resolution * (np.arange(size) + 0.5)
    return np.meshgrid(c, c)


def ground_truth(center, disks, size=100, resolution=0.1):
    x, y = cell_centres(size, resolution)
    out = np.full((size, size), FREE, np.uint8)
    for dx, dy, r in np.asarray(disks, float).reshape(-1, 3):
        inside = (x - (dx - center[0])) ** 2 + (y - (dy - center[1])) ** 2 < r * r
        out[inside] = OCCUPIED
    return out


def observation_from_scan(center, heading, ranges, detections, fov_radius=3.0, fov=2 * np.pi,
                          range_min=0.0, range_max=25.0, size=100, resolution=0.1):
    x, y = cell_centres(size, resolution)
    n = len(ranges)
    _, a0, inc = beam_angles(n, fov)
    dist = np.hypot(x, y)
    bearing = np.arctan2(y, x) - heading
    bearing = a0 + np.mod(bearing - a0, 2 * np.pi)
    k = np.floor((bearing - a0) / inc + 0.5).astype(int)
    full = fov >= 2 * np.pi - 1e-12
    if full:
        valid = np.ones_like(k, bool)
        k = k % n
    else:
        kb = np.floor((bearing - 2 * np.pi - a0) / inc + 0.5).astype(int)
        k = np.where((k >= 0) & (k < n), k, kb)
        valid = (k >= 0) & (k < n)
        k = np.clip(k, 0, n - 1)
    r = np.asarray(ranges, np.float32)[k].astype(np.float64)
    with np.errstate(invalid="ignore"):
        seen = np.where(np.isposinf(r), dist <= range_max,
                        (r >= range_min) & (r <= range_max) & (dist < r))
    seen &= valid & (dist < fov_radius) & ~np.isnan(r)
    out = np.full((size, size), UNKNOWN, np.uint8)
    out[seen] = FREE
    for dx, dy, rad in np.asarray(detections, float).reshape(-1, 3):
        out[(x - (dx - center[0])) ** 2 + (y - (dy - center[1])) ** 2 < rad * rad] = OCCUPIED
    return out


def observation_analytic(center, disks, fov_radius=3.0, size=100, resolution=0.1):
    """Exact shadows: a cell is free when the segment robot -> cell centre passes no disk."""
    x, y = cell_centres(size, resolution)
    disks = np.asarray(disks, float).reshape(-1, 3)
    qq = x * x + y * y
    blocked = np.zeros((len(disks), size, size), bool)
    inside = np.zeros_like(blocked)
    for i, (dx, dy, r) in enumerate(disks):
        cx, cy = dx - center[0], dy - center[1]
        t = np.clip(np.where(qq > 0, (cx * x + cy * y) / np.where(qq > 0, qq, 1), 0), 0, 1)
        blocked[i] = (cx - t * x) ** 2 + (cy - t * y) ** 2 < r * r
        inside[i] = (x - cx) ** 2 + (y - cy) ** 2 < r * r
    in_fov = np.hypot(x, y) < fov_radius
    out = np.full((size, size), UNKNOWN, np.uint8)
    out[in_fov & ~blocked.any(0)] = FREE
    detected = np.zeros(len(disks), np.uint8)
    only = blocked.sum(0) == 1
    for i in range(len(disks)):
        detected[i] = np.any(inside[i] & only & in_fov)
    for i in np.flatnonzero(detected):
        out[inside[i]] = OCCUPIED
    return out, detected
