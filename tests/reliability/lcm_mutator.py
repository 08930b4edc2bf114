"""Structure-aware mutations of pas_lcm messages, and the seed messages they start from.

Shared by the Python fuzz test (test_lcm_fuzz.py) and the corpus writer (corpus/make_lcm_seeds.py).
Mutations: bit flips, interesting bytes, hostile 32-bit lengths and 64-bit values written at
random offsets and at the known length field, NaN/inf/huge doubles, truncation, extension,
splicing across types, chunk duplication and deletion.
"""

from __future__ import annotations

import random
import struct
from pathlib import Path

CORPUS = Path(__file__).resolve().parent / "corpus" / "lcm"
TYPES = ("observation_t", "velocity_cmd_t", "heartbeat_t")

INTERESTING_BYTES = [0x00, 0x01, 0x02, 0x03, 0x7F, 0x80, 0xFE, 0xFF]
INTERESTING_I32 = [0, 1, -1, 2, 7, 8, 63, 64, 65, 100, 1024, 1025, 40000, 2**24, 2**31 - 1,
                   -(2**31), 64 * 1024 * 1024, 64 * 1024 * 1024 + 1]
INTERESTING_F64 = [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 5e-324, -0.0, 0.0,
                   1e5 + 1, 100.0000001, 10.0000001, 1e-300]
INTERESTING_I64 = [0, 1, -1, 2**63 - 1, -(2**63)]


def make_observation(M, frames=1, rows=8, cols=8, seq=1):
    o = M.types.observation_t()
    o.utime, o.seq, o.schema_version, o.episode_id, o.kinematics = 1_700_000_000_000_000, seq, \
        M.SCHEMA_VERSION, 3, 0
    o.x, o.y, o.theta, o.vx, o.vy, o.v, o.omega = 1.0, -2.0, 0.5, 0.1, 0.2, 0.3, 0.4
    o.goal_x, o.goal_y, o.time_step, o.resolution = 0.0, 0.0, 0.25, 0.1
    o.num_frames, o.rows, o.cols = frames, rows, cols
    o.num_cells = frames * rows * cols
    o.grid = bytes(i % 3 for i in range(o.num_cells))
    return o


def make_command(M, seq=5, kinematics=0):
    c = M.types.velocity_cmd_t()
    c.utime, c.seq, c.schema_version, c.kinematics = 1_700_000_000_000_000, seq, M.SCHEMA_VERSION, \
        kinematics
    c.vx, c.vy, c.v, c.omega = (0.5, -0.25, 0.0, 0.0) if kinematics == 0 else (0, 0, 0.3, -0.2)
    c.obs_seq, c.obs_utime, c.episode_id, c.inference_ms = 4, 123, 1, 2.5
    return c


def make_heartbeat(M):
    h = M.types.heartbeat_t()
    h.utime, h.seq, h.schema_version, h.state, h.kinematics = 10, 1, M.SCHEMA_VERSION, 2, 0
    h.model_sha256 = bytes(range(32))
    h.answered, h.skipped, h.rejected = 7, 1, 2
    h.latency_p50_ms, h.latency_p99_ms, h.latency_max_ms = 1.0, 2.0, 3.0
    return h


def valid_seeds(M) -> dict:
    """Valid encoded messages of each type (small grids keep the fuzz fast)."""
    return {
        "observation_t": [make_observation(M).encode(), make_observation(M, 2, 8, 9).encode(),
                          make_observation(M, 4, 16, 16, seq=9).encode()],
        "velocity_cmd_t": [make_command(M).encode(), make_command(M, 6, 1).encode()],
        "heartbeat_t": [make_heartbeat(M).encode()],
    }


def corpus_seeds() -> dict:
    """Committed corpus files (seeds and regression crashers), by type."""
    out = {}
    for t in TYPES:
        folder = CORPUS / t
        out[t] = [p.read_bytes() for p in sorted(folder.glob("*"))] if folder.is_dir() else []
    return out


def mutate(rng: random.Random, data: bytes, others: list, length_offset: int | None) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 5)):
        op = rng.random()
        n = len(b)
        if op < 0.25 and n:
            i = rng.randrange(n)
            b[i] ^= 1 << rng.randrange(8)
        elif op < 0.35 and n:
            b[rng.randrange(n)] = rng.choice(INTERESTING_BYTES)
        elif op < 0.47 and n >= 4:
            at = length_offset if (length_offset is not None and length_offset + 4 <= n
                                   and rng.random() < 0.5) else rng.randrange(n - 3)
            struct.pack_into(">i", b, at, rng.choice(INTERESTING_I32))
        elif op < 0.57 and n >= 8:
            at = 8 + 8 * rng.randrange(max(1, (n - 8) // 8)) if rng.random() < 0.5 else rng.randrange(n - 7)
            if at + 8 <= n:
                if rng.random() < 0.7:
                    struct.pack_into(">d", b, at, rng.choice(INTERESTING_F64))
                else:
                    struct.pack_into(">q", b, at, rng.choice(INTERESTING_I64))
        elif op < 0.67:
            del b[rng.randrange(n + 1):]
        elif op < 0.75:
            b += bytes(rng.randrange(256) for _ in range(rng.choice([1, 1, 2, 4, 8, 64])))
        elif op < 0.83 and others:
            other = rng.choice(others)
            cut = rng.randrange(len(other) + 1)
            b = b[:rng.randrange(n + 1)] + bytearray(other[cut:])
        elif op < 0.91 and n:
            i = rng.randrange(n)
            j = min(n, i + rng.randint(1, 16))
            b[i:i] = b[i:j]
        elif n:
            i = rng.randrange(n)
            del b[i:i + rng.randint(1, 16)]
    return bytes(b)
