"""Fuzz of configuration loading (pas.config.load_config): files and ``key.path=value`` overrides.

Kinds: fuzz tests with hypothesis. Documents are built from real key paths of the schema (so
the typed merge is reached) mixed with garbage keys, and from YAML scalars chosen for their
traps: YAML 1.1 booleans, exponent floats without a dot, .nan/.inf, hex/octal/underscored ints,
dates, !!binary, !!python tags, anchors and aliases, unhashable keys, ints too large for a float,
deep nesting, NUL and invalid UTF-8 bytes.

Property (RELIABILITY.md, "config"): loading either returns a Config or raises ConfigError -- never
any other exception -- and a Config that loads is accepted by the compiled core and survives a
save/load round trip unchanged.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile

from hypothesis import example, given, strategies as st

from pas import _core
from pas.config import Config, ConfigError, config_hash, load_config, save_config


def _paths(obj, prefix=()):
    out = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out.append(prefix + (f.name,))
            out += _paths(v, prefix + (f.name,))
        else:
            out.append(prefix + (f.name,))
    return out


KEY_PATHS = _paths(Config())
TRAP_SCALARS = [
    "1e-3", "1E5", "-1e-300", "1e400", "-1e400", ".nan", ".inf", "-.inf", "NaN", "off", "NO", "yes",
    "on", "y", "true", "false", "True", "~", "null", "", "0", "-0", "0x1F", "0o17", "017", "1_000",
    "+12", "1.", ".5", "2024-01-01", "2001-12-14t21:59:43.10-05:00", "!!binary aGVsbG8=",
    "!!python/object:os.system {}", "!!python/name:os.system", "!!str 5", "!!int '7'",
    "!!float '1'", "'quoted'", '"\\x00"', '"\\t"', "[1, 2]", "[]", "{}", "{a: 1}",
    "[[[[[[[[[[1]]]]]]]]]]", "1" + "0" * 400, "-" + "9" * 30, "&a 3", "*a", "*undefined",
    "!!set {a, b}", "!!omap [a: 1]", "[0.4, 0.6]", "[32, 64, 128, 64, 32]", "[0.6, 0.4]",
    "holonomic", "unicycle", "scan", "analytic", "pas-vae", "gt-orca", "auto", "cuda", "|\n  x",
    "? [1, 2]\n  : 3", "0.25", "2.0", "100", "1000000", "4", "1", "-1", "1.5", "3.141592653589793",
]

scalar = st.one_of(st.sampled_from(TRAP_SCALARS),
                   st.integers(-2**70, 2**70).map(str),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.text(max_size=20).map(lambda t: repr(t)))
key = st.one_of(st.sampled_from(KEY_PATHS).map(lambda p: p[-1]),
                st.sampled_from(["", "1", "~", "[1, 2]", "? [1]", "<<", "*a", "a b", "env.grid",
                                 "ENV", "\u00e9t\u00e9", "x" * 200]),
                st.text(min_size=1, max_size=10))


@st.composite
def documents(draw):
    """A YAML text: mostly real nested key paths, some garbage, each with a trap value."""
    lines = []
    for _ in range(draw(st.integers(0, 6))):
        if draw(st.integers(0, 4)):
            path = draw(st.sampled_from(KEY_PATHS))
        else:
            path = tuple(draw(st.lists(key, min_size=1, max_size=3)))
        for depth, k in enumerate(path[:-1]):
            lines.append("  " * depth + f"{k}:")
        lines.append("  " * (len(path) - 1) + f"{path[-1]}: {draw(scalar)}")
    if draw(st.integers(0, 9)) == 0:
        lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(
            ["---", "...", "%YAML 1.1", "\t", "- 1", "[", "}", "\x00", "&a", "\ufeff"])))
    return "\n".join(lines) + "\n"


def load_text(data: bytes):
    fd, path = tempfile.mkstemp(suffix=".yaml")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        return load_config([path])
    finally:
        os.unlink(path)


def check_outcome(fn):
    """Runs fn; returns the Config or None for ConfigError. Anything else fails the test."""
    try:
        cfg = fn()
    except ConfigError:
        return None
    assert isinstance(cfg, Config)
    # Accepted by the loader => accepted by the core, and stable across save/load.
    _core.validate_env_params(cfg.env_params())
    with tempfile.TemporaryDirectory() as d:
        save_config(cfg, os.path.join(d, "c.yaml"))
        again = load_config([os.path.join(d, "c.yaml")])
    assert config_hash(again) == config_hash(cfg)
    return cfg


# Regression seeds: inputs that once escaped as another exception type.
@example(doc="env:\n  scenario:\n    time_step: 1" + "0" * 400 + "\n")   # OverflowError
@example(doc="? [1, 2]\n: 3\n")                                          # TypeError
@example(doc="a: " + "[" * 3000 + "]" * 3000 + "\n")                     # RecursionError
@example(doc="env:\n  scenario:\n    max_steps: 2000000\n")              # core refuses
@given(doc=documents())
def test_random_yaml_files_raise_only_config_error_fuzz_test(doc):
    check_outcome(lambda: load_text(doc.encode()))


@example(data=b"env:\n  scenario:\n    time_step: \xff\xfe\n")            # UnicodeDecodeError
@example(data=b"\xef\xbb\xbfenv: {}\n")                                  # UTF-8 BOM
@given(data=st.binary(max_size=200))
def test_random_bytes_raise_only_config_error_fuzz_test(data):
    check_outcome(lambda: load_text(data))


@example(text="ppo.learning_rate=" + "[" * 3000)                         # RecursionError
@example(text="ppo.total_steps=1" + "0" * 400)
@example(text="env.scenario.time_step=1" + "0" * 400)                     # OverflowError
@given(text=st.one_of(
    st.tuples(st.sampled_from(KEY_PATHS).map(".".join), scalar).map("=".join),
    st.text(max_size=40)))
def test_random_overrides_raise_only_config_error_fuzz_test(text):
    check_outcome(lambda: load_config([], [text]))


def test_every_field_at_its_documented_bounds_loads():
    """Each numeric field at lo (or just above an open lo) and at hi is accepted everywhere."""
    checked = 0
    for path in KEY_PATHS:
        obj = Config()
        for k in path[:-1]:
            obj = getattr(obj, k)
        f = {f.name: f for f in dataclasses.fields(obj)}[path[-1]]
        default = getattr(obj, path[-1])
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            continue
        for bound in ("lo", "hi"):
            v = f.metadata.get(bound)
            if v is None:
                continue
            if bound == "lo" and f.metadata.get("lo_open"):
                v = v + (1 if isinstance(default, int) else 1e-9)
            v = type(default)(v)
            try:
                cfg = load_config([], [f"{'.'.join(path)}={v!r}"])
            except ConfigError as e:  # a cross-check on another field may refuse it: fine
                assert "must" in str(e)
                continue
            _core.validate_env_params(cfg.env_params())
            checked += 1
    assert checked > 30
