"""pas_lcm types and the guarded decoders: round trips and hostile messages.

Kinds: round-trip tests, hostile-input tests (truncated, oversized, wrong type, huge or negative
lengths, NaN, out-of-range), and a mutation fuzz (every mutated message is either decoded into a
valid message or rejected with a reason; nothing else escapes).
"""

import collections
import math
import random
import struct

import pytest

from pas.deploy import lcm_msgs as M


def make_obs(frames=4, rows=100, cols=100, seq=1):
    o = M.types.observation_t()
    o.utime, o.seq, o.schema_version, o.episode_id, o.kinematics = 1_700_000_000_000_000, seq, \
        M.SCHEMA_VERSION, 3, 1
    o.x, o.y, o.theta, o.vx, o.vy, o.v, o.omega = 1.0, -2.0, 0.5, 0.1, 0.2, 0.3, 0.4
    o.goal_x, o.goal_y, o.time_step, o.resolution = 0.0, 0.0, 0.25, 0.1
    o.obs_orca_action = [0.05, -0.2]
    o.num_frames, o.rows, o.cols = frames, rows, cols
    o.num_cells = frames * rows * cols
    o.grid = bytes(i % 3 for i in range(o.num_cells))
    return o


def make_cmd(seq=5):
    c = M.types.velocity_cmd_t()
    c.utime, c.seq, c.schema_version, c.kinematics = 1_700_000_000_000_000, seq, M.SCHEMA_VERSION, 0
    c.vx, c.vy, c.obs_seq, c.obs_utime, c.episode_id, c.inference_ms = 0.5, -0.25, 4, 123, 1, 2.5
    return c


def make_hb():
    h = M.types.heartbeat_t()
    h.utime, h.seq, h.schema_version, h.state, h.kinematics = 10, 1, M.SCHEMA_VERSION, 2, 0
    h.model_sha256 = bytes(range(32))
    h.answered, h.latency_p50_ms, h.latency_p99_ms, h.latency_max_ms = 7, 1.0, 2.0, 3.0
    return h


def test_observation_round_trip():
    o = make_obs()
    d = M.decode_observation(o.encode())
    for f in o.__slots__:
        mine, theirs = getattr(d, f), getattr(o, f)
        assert (list(mine) == list(theirs)) if f == "obs_orca_action" else mine == theirs, f
    assert M.decode_any(o.encode())[0] == "observation_t"


def test_an_observation_of_schema_version_1_is_named_as_such():
    """Version 1 had no obs_orca_action: its fingerprint is another, and the message is refused
    as an old version, not as an unknown type."""
    v2 = make_obs(1, 8, 8).encode()
    after = 8 + 8 + 8 + 4 + 8 + 1 + 9 * 8  # fingerprint .. goal_y
    v1 = M.OBSERVATION_V1_FINGERPRINT + v2[8:after] + v2[after + 16:]
    for decode in (M.decode_observation, M.decode_any):
        with pytest.raises(M.MessageRejected, match="version 1") as e:
            decode(v1)
        assert e.value.reason == "schema_version"


def test_an_installed_package_of_other_message_files_is_passed_over():
    """pas_lcm generated from an older pas's msgs (an observation_t without obs_orca_action) does
    not fit this pas's definitions; the one in use does."""
    import types as pytypes

    assert M._fits_definitions(M.types._pkg)
    cls = M.types.observation_t
    old = pytypes.SimpleNamespace(**{n: getattr(M.types, n) for n in M._TYPE_NAMES})
    keep = [i for i, n in enumerate(cls.__slots__) if n != "obs_orca_action"]
    old.observation_t = type("observation_t", (), {
        "__slots__": [cls.__slots__[i] for i in keep],
        "__typenames__": [cls.__typenames__[i] for i in keep]})
    assert not M._fits_definitions(old)


def test_command_and_heartbeat_round_trip():
    c, h = make_cmd(), make_hb()
    dc, dh = M.decode_velocity_cmd(c.encode()), M.decode_heartbeat(h.encode())
    assert (dc.vx, dc.vy, dc.obs_seq, dc.obs_utime) == (0.5, -0.25, 4, 123)
    assert dh.model_sha256 == bytes(range(32)) and dh.state == 2


@pytest.mark.parametrize("cut", [0, 4, 7, 8, 60, 140, 141, 40140])
def test_truncated_observation_rejected(cut):
    data = make_obs().encode()[:cut]
    with pytest.raises(M.MessageRejected) as e:
        M.decode_observation(data)
    assert e.value.reason in ("truncated", "bad_size")


def test_trailing_bytes_rejected():
    with pytest.raises(M.MessageRejected, match="bad_size"):
        M.decode_observation(make_obs().encode() + b"\0")
    with pytest.raises(M.MessageRejected, match="bad_size"):
        M.decode_velocity_cmd(make_cmd().encode() + b"\0")
    with pytest.raises(M.MessageRejected, match="bad_size"):
        M.decode_velocity_cmd(make_cmd().encode()[:-1])


def test_wrong_type_rejected():
    with pytest.raises(M.MessageRejected, match="wrong_type"):
        M.decode_velocity_cmd(make_obs().encode())
    with pytest.raises(M.MessageRejected, match="wrong_type"):
        M.decode_observation(make_cmd().encode())
    with pytest.raises(M.MessageRejected, match="wrong_type"):
        M.decode_any(b"\x01" * 64)
    with pytest.raises(M.MessageRejected):
        M.decode_any(b"abc")


@pytest.mark.parametrize("n", [2**31 - 1, -1, -(2**31), M.MAX_GRID_CELLS + 1, 40001])
def test_hostile_length_rejected_before_allocation(n):
    """A 200-byte message claiming n cells is refused from its size alone."""
    data = bytearray(make_obs(1, 8, 8).encode())
    header = len(data) - 64
    struct.pack_into(">i", data, header - 4, n)
    with pytest.raises(M.MessageRejected) as e:
        M.decode_observation(bytes(data))
    assert e.value.reason in ("bad_length", "bad_size")


def test_inconsistent_dims_rejected():
    o = make_obs(1, 8, 8)
    o.rows = 9
    with pytest.raises(M.MessageRejected, match="bad_length"):
        M.decode_observation(o.encode())


@pytest.mark.parametrize("field,value", [("x", math.nan), ("goal_y", math.inf), ("vx", -math.inf),
                                         ("time_step", 0.0), ("resolution", math.nan),
                                         ("x", 1e9), ("omega", 1e3),
                                         ("obs_orca_action", [math.nan, 0.0]),
                                         ("obs_orca_action", [0.0, -math.inf]),
                                         ("obs_orca_action", [1e3, 0.0])])
def test_non_finite_or_out_of_range_observation_rejected(field, value):
    o = make_obs(1, 8, 8)
    setattr(o, field, value)
    with pytest.raises(M.MessageRejected) as e:
        M.decode_observation(o.encode())
    assert e.value.reason in ("non_finite", "out_of_range")


@pytest.mark.parametrize("field,value", [("vx", math.nan), ("omega", math.inf), ("v", 1e6),
                                         ("inference_ms", math.nan), ("schema_version", M.SCHEMA_VERSION + 1),
                                         ("kinematics", 7), ("seq", 0), ("obs_seq", -3)])
def test_bad_command_rejected(field, value):
    c = make_cmd()
    setattr(c, field, value)
    with pytest.raises(M.MessageRejected):
        M.decode_velocity_cmd(c.encode())


def test_bad_grid_code_rejected():
    o = make_obs(1, 8, 8)
    o.grid = bytes([0] * 63 + [7])
    with pytest.raises(M.MessageRejected, match="out_of_range"):
        M.decode_observation(o.encode())


def test_reject_counter_counts():
    rc = M.RejectCounter()
    for data in (b"", make_cmd().encode()[:-2], make_obs().encode()):
        try:
            M.decode_velocity_cmd(data)
        except M.MessageRejected as e:
            rc.add(e.reason)
    assert rc.total == 3 and rc.by_reason["wrong_type"] == 1


def test_mutation_fuzz_never_escapes():
    """Random byte flips, cuts and extensions: decoded and valid, or MessageRejected."""
    rng = random.Random(0)
    seeds = [make_obs(1, 8, 8).encode(), make_cmd().encode(), make_hb().encode()]
    decoded, reasons = collections.Counter(), collections.Counter()
    for i in range(6000):
        data = bytearray(rng.choice(seeds))
        for _ in range(rng.randint(1, 4)):
            op = rng.random()
            if op < 0.6 and data:
                data[rng.randrange(len(data))] = rng.randrange(256)
            elif op < 0.8:
                del data[rng.randrange(len(data) + 1):]
            else:
                data += bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
        try:
            name, msg = M.decode_any(bytes(data))
        except M.MessageRejected as e:
            reasons[e.reason] += 1
            continue
        decoded[name] += 1
        if name == "velocity_cmd_t":
            assert all(math.isfinite(getattr(msg, f)) for f in ("vx", "vy", "v", "omega"))
        # what was accepted is a valid message: it re-encodes to the same bytes
        assert msg.encode() == bytes(data)
    # Both outcomes are reached: every type decodes now and then (a decoder that refuses
    # everything fails), most mutations are refused, for several reasons.
    assert set(decoded) == {"observation_t", "velocity_cmd_t", "heartbeat_t"}, decoded
    assert sum(reasons.values()) > 3000 and len(reasons) >= 4, reasons


# ---- the hub's faulty wire (python -m pas.lcm_tools hub --drop P --swap P --seed S) ------------

def _wire(faults, messages, channel="C"):
    """What the wire relays for `messages` arriving 10 ms apart, then after every hold expired."""
    out = []
    for i, m in enumerate(messages):
        out += faults.admit(channel, m, 0.01 * i)
    out += [m for _, m in faults.expired(1e9)]
    return out


def test_perfect_wire_relays_everything_in_order():
    from pas.deploy.lcm_tools import WireFaults

    msgs = [bytes([i]) for i in range(50)]
    assert _wire(WireFaults(0.0, 0.0, seed=1), msgs) == msgs


def test_swap_reverses_neighbours_and_drop_removes():
    from pas.deploy.lcm_tools import WireFaults

    msgs = [bytes([i]) for i in range(6)]
    assert _wire(WireFaults(swap=1.0), msgs) == [msgs[i] for i in (1, 0, 3, 2, 5, 4)]
    assert _wire(WireFaults(drop=1.0), msgs) == []
    f = WireFaults(drop=0.2, swap=0.3, seed=7)
    out = _wire(f, [bytes([i]) for i in range(200)])
    # every message relayed once at most; the lost ones are the counted drops; some are reordered
    assert len(out) == len(set(out)) == 200 - f.dropped["C"]
    assert 20 <= f.dropped["C"] <= 60 and f.swapped["C"] >= 20
    assert sum(a > b for a, b in zip(out, out[1:])) == f.swapped["C"]
    # the same seed and traffic give the same faults
    assert _wire(WireFaults(drop=0.2, swap=0.3, seed=7), [bytes([i]) for i in range(200)]) == out


def test_a_held_message_without_successor_goes_out_late_per_channel():
    from pas.deploy.lcm_tools import WireFaults

    f = WireFaults(swap=1.0, max_hold=0.5)
    assert f.admit("A", b"a1", 0.0) == [] and f.admit("B", b"b1", 0.1) == []
    assert f.expired(0.4) == []  # neither older than 0.5 s yet
    assert f.expired(0.55) == [("A", b"a1")]
    assert f.admit("B", b"b2", 0.56) == [b"b2", b"b1"]  # B's hold: swapped, not late


@pytest.mark.parametrize("p", [-0.1, 1.5, math.nan])
def test_wire_fault_probabilities_are_checked(p):
    from pas.deploy.lcm_tools import WireFaults

    with pytest.raises(ValueError, match="probability"):
        WireFaults(drop=p)


def test_hub_process_swaps_on_the_wire_and_reports_counts(tmp_path):
    """A real hub process with --swap 1: two clients' messages arrive pairwise reversed, and the
    exit line counts them."""
    lcm = pytest.importorskip("lcm")
    from pas.deploy.lcm_tools import start_hub, stop_process

    log = open(tmp_path / "hub.log", "w")
    hub, url = start_hub(swap=1.0, seed=3, log=log)
    try:
        tx, rx = lcm.LCM(url), lcm.LCM(url)
        got = []
        rx.subscribe("T", lambda c, d: got.append(int(d)))
        rx.handle_timeout(100)  # the subscription reaches the hub before the first publish
        for i in range(4):
            tx.publish("T", str(i).encode())
            rx.handle_timeout(50)
        for _ in range(20):
            if len(got) == 4:
                break
            rx.handle_timeout(50)
    finally:
        stop_process(hub)
        log.close()
    assert got == [1, 0, 3, 2]
    last = (tmp_path / "hub.log").read_text().splitlines()[-1]
    assert "relayed 4 (T 4), dropped 0, swapped 2 (T 2)" in last, last


def test_free_ports_are_distinct_bindable_and_outside_the_ephemeral_range():
    import socket
    from pas.deploy.lcm_tools import _ephemeral_low, free_port
    ports = [free_port() for _ in range(50)]
    assert len(set(ports)) == 50
    low = _ephemeral_low()
    if low > 11000:  # room below it: no outgoing connection can take these before a bind
        assert all(10000 <= p < low for p in ports)
    for p in ports[:5]:
        with socket.socket() as s:
            s.bind(("127.0.0.1", p))
