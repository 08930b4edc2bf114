"""Mutation fuzz of the guarded Python LCM decoders (pas.lcm_msgs), per message type.

Kinds: fuzz tests. Each type's seeds (valid messages plus the committed corpus in
corpus/lcm/<type>/) are mutated structure-aware (lcm_mutator.py) and fed to the type's decoder
and to decode_any. CI: 3000 messages per type; PAS_SLOW=1: 1e6 per type (RELIABILITY.md "LCM":
0 crashes, 0 uncaught exceptions, peak RSS growth <= 16 MB). An input that escapes as anything
but MessageRejected is written to corpus/lcm/<type>/crash-<sha1> (commit it as a regression
seed) before the test fails.

Accepted messages must satisfy what the decoders promise: finite fields, lengths consistent with
the grid dimensions, grid codes in {0, 1, 2}, counters and sequence numbers in range.
"""

from __future__ import annotations

import collections
import hashlib
import math
import random
import time

import pytest

from helpers import peak_rss_kb, scale
from lcm_mutator import CORPUS, TYPES, corpus_seeds, valid_seeds, mutate

M = pytest.importorskip("pas.deploy.lcm_msgs")
try:
    M.types.observation_t
except Exception as e:  # no lcm-gen / lcm wheel on this machine
    pytest.skip(f"pas_lcm types unavailable: {e}", allow_module_level=True)

DECODERS = {"observation_t": M.decode_observation, "velocity_cmd_t": M.decode_velocity_cmd,
            "heartbeat_t": M.decode_heartbeat}


def check_accepted(name, msg):
    assert msg.schema_version == M.SCHEMA_VERSION and msg.seq >= 1 and msg.utime >= 0
    if name == "observation_t":
        for f in ("x", "y", "theta", "vx", "vy", "v", "omega", "goal_x", "goal_y", "time_step",
                  "resolution"):
            assert math.isfinite(getattr(msg, f)), f
        assert msg.num_frames * msg.rows * msg.cols == msg.num_cells == len(msg.grid)
        assert max(msg.grid, default=0) <= 2
    elif name == "velocity_cmd_t":
        for f in ("vx", "vy", "v", "omega"):
            v = getattr(msg, f)
            assert math.isfinite(v) and abs(v) <= M.MAX_ABS_SPEED, f
        assert msg.obs_seq >= 1 and msg.kinematics in (0, 1)
    else:
        assert msg.state in (0, 1, 2, 3) and min(msg.answered, msg.skipped, msg.rejected) >= 0
        assert len(msg.model_sha256) == 32


def _save_crasher(name, data):
    folder = CORPUS / name
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"crash-{hashlib.sha1(data).hexdigest()[:16]}"
    path.write_bytes(data)
    return path


def fuzz(name: str, n: int, seed: int):
    seeds = valid_seeds(M)
    corpus = corpus_seeds()
    mine = seeds[name] + corpus[name]
    others = [d for t in TYPES for d in seeds[t] + corpus[t]]
    length_offset = M._fixed_size(M.types.observation_t) - 4 if name == "observation_t" else None
    decode = DECODERS[name]
    rng = random.Random(seed)
    reasons = collections.Counter()
    accepted = 0

    def one(data):
        nonlocal accepted
        try:
            try:
                msg = decode(data)
            except M.MessageRejected as e:
                reasons[e.reason] += 1
            else:
                accepted += 1
                check_accepted(name, msg)
            try:
                got, msg = M.decode_any(data)
                check_accepted(got, msg)
            except M.MessageRejected:
                pass
        except BaseException:
            path = _save_crasher(name, data)
            print(f"crasher saved to {path}")
            raise

    for _ in range(2000):  # warm-up: caches, fixed sizes, allocator arenas
        one(mutate(rng, rng.choice(mine), others, length_offset))
    before = peak_rss_kb()
    t0 = time.perf_counter()
    for _ in range(n):
        one(mutate(rng, rng.choice(mine), others, length_offset))
    dt = time.perf_counter() - t0
    growth = peak_rss_kb() - before
    print(f"{name}: {n} mutated messages in {dt:.1f} s, accepted {accepted}, "
          f"rejected {dict(reasons)}, peak RSS +{growth} kB")
    return accepted, reasons, growth


@pytest.mark.parametrize("name", TYPES)
def test_mutated_messages_are_decoded_or_rejected_fuzz_test(name):
    n = scale(3000, 3000)
    accepted, reasons, growth = fuzz(name, n, seed=TYPES.index(name))
    # The mutator reaches both outcomes (counts include the 2000 warm-up messages): most
    # mutations are refused, for several reasons, and some still decode; a decoder that accepted
    # everything, or refused everything for one reason, fails here.
    assert 10 <= accepted <= (n + 2000) // 2, (accepted, dict(reasons))
    assert len(reasons) >= 3, dict(reasons)
    assert growth <= 16 * 1024


@pytest.mark.slow
@pytest.mark.parametrize("name", TYPES)
def test_1e6_mutated_messages_per_type_fuzz_test(name):
    n = scale(1_000_000, 1_000_000)
    accepted, reasons, growth = fuzz(name, n, seed=12345)
    assert growth <= 16 * 1024, f"peak RSS grew by {growth} kB"


def test_committed_corpus_replays_cleanly():
    """Every committed seed and regression crasher: decoded and valid, or MessageRejected."""
    corpus = corpus_seeds()
    assert sum(len(v) for v in corpus.values()) >= 10, "corpus/lcm is missing"
    for name, items in corpus.items():
        for data in items:
            for dec in DECODERS.values():
                try:
                    dec(data)
                except M.MessageRejected:
                    pass
            try:
                got, msg = M.decode_any(data)
                check_accepted(got, msg)
            except M.MessageRejected:
                pass


def test_non_bytes_inputs_are_rejected():
    for bad in [None, 3, "text", [1, 2, 3], bytearray(b"\0" * 200), memoryview(b"\0" * 200)]:
        for dec in list(DECODERS.values()) + [M.decode_any]:
            with pytest.raises(M.MessageRejected):  # rejected, never accepted, nothing else
                dec(bad)
