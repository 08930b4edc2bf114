"""The Python schema is the source of every env parameter; the core must agree with it.

``_core.env_param_spec()`` lists, from the one C++ table that the dict readers and the
validation also use, each parameter's default and range. Every field of the schema's env
section must be read by the core with the same default and range (a field that takes a
per-episode range also as X_max, the layout's mix also as layout_mix), and the core must read
nothing the schema lacks. The output buffers are listed once (``_core.BATCH_BUFFERS``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pas import _core
from pas.config import EnvConfig, RobotOrcaConfig
from pas.config.schema import PYTHON_ONLY_ENV_FIELDS
from pas.sim.envs import make_buffers


def schema_spec(obj, skip=()) -> dict:
    """{key: (default, lo, hi, lo_open, choices)} of a schema dataclass, nested like the core's."""
    out = {}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = schema_spec(value)
            continue
        m = f.metadata
        choices = tuple(m["choices"]) if m.get("choices") else None
        out[f.name] = (value, m.get("lo"), m.get("hi"), bool(m.get("lo_open")), choices)
        if m.get("ranged"):
            # The core's upper end of a per-episode range: -1 (a single value) or lo..hi.
            out[f"{f.name}_max"] = (type(value)(-1), -1, m.get("hi"), False, None)
        if m.get("mix"):
            # The core's probability per episode of the mix's other layout: 0 (no mix) to 1.
            out[f"{f.name}_mix"] = (0.0, 0, 1, False, None)
    return out


def flat(spec: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in spec.items():
        if isinstance(value, dict):
            out.update(flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


SCHEMA = flat(schema_spec(EnvConfig(), skip=PYTHON_ONLY_ENV_FIELDS))
CORE = flat(_core.env_param_spec())


def test_every_schema_env_field_is_read_by_the_core_and_vice_versa():
    assert sorted(set(SCHEMA) - set(CORE)) == [], "schema fields the core would not read"
    assert sorted(set(CORE) - set(SCHEMA)) == [], "core parameters missing from the schema"


@pytest.mark.parametrize("key", sorted(SCHEMA))
def test_schema_default_and_range_equal_the_core(key):
    default, lo, hi, lo_open, choices = SCHEMA[key]
    c_default, c_lo, c_hi, c_lo_open, c_choices = CORE[key]
    assert type(default) is type(c_default) and default == c_default, "default"
    assert (lo, hi, lo_open) == (c_lo, c_hi, c_lo_open), "range"
    assert choices == c_choices, "choices"


def test_robot_orca_defaults_and_ranges_equal_the_core():
    assert schema_spec(RobotOrcaConfig()) == _core.robot_orca_param_spec()


def test_python_only_fields_are_exactly_the_ones_dropped_for_the_core():
    params = EnvConfig().core_params()
    assert not set(PYTHON_ONLY_ENV_FIELDS) & set(params)
    assert set(flat(params)) == set(CORE)
    _core.validate_env_params(params)  # and the core accepts it as it is


@pytest.mark.parametrize("key", sorted(k for k, v in SCHEMA.items() if v[1] is not None))
def test_the_core_refuses_just_below_the_lower_bound_and_accepts_it(key):
    default, lo, _hi, lo_open, _ = SCHEMA[key]
    section, _, name = key.rpartition(".")

    def params_with(value):
        p = EnvConfig().core_params()
        (p[section] if section else p)[name] = value
        return p

    bad = lo if lo_open else (lo - 1 if isinstance(default, int) else lo - 1e-9)
    with pytest.raises(ValueError, match=key):
        _core.validate_env_params(params_with(bad))
    if not lo_open and key not in ("scenario.human_radius_max", "scenario.human_speed_max"):
        _core.validate_env_params(params_with(lo))  # a closed bound is itself valid


@pytest.mark.parametrize("key", sorted(k for k, v in SCHEMA.items() if v[2] is not None))
def test_the_core_refuses_just_above_the_upper_bound(key):
    default, _lo, hi, _, _ = SCHEMA[key]
    section, _, name = key.rpartition(".")
    p = EnvConfig().core_params()
    (p[section] if section else p)[name] = hi + 1 if isinstance(default, int) else hi + 1e-6
    with pytest.raises(ValueError, match=key):
        _core.validate_env_params(p)


@pytest.mark.parametrize("grid_dtype", ["uint8", "float16"])
@pytest.mark.parametrize("kinematics", ["holonomic", "unicycle"])
def test_make_buffers_allocates_every_listed_buffer_as_the_core_checks_it(grid_dtype, kinematics):
    cfg = EnvConfig(grid_dtype=grid_dtype, obs_frames=3, gt_frames=2)
    cfg.scenario.kinematics = kinematics
    names = [b[0] for b in _core.BATCH_BUFFERS]
    assert len(names) == len(set(names)) == 19  # wall_collision the newest
    core = _core.BatchEnv(2, cfg.core_params(), 0)
    bufs = make_buffers(2, cfg)
    assert list(bufs) == names
    core.set_buffers(bufs, grid_dtype)  # every dtype and shape is what the core checks
    assert bufs["obs"].dtype == (np.uint8 if grid_dtype == "uint8" else np.float16)
    assert bufs["state"].shape == (2, 7 if kinematics == "unicycle" else 4)
    assert bufs["gt"].shape == (2, 2, 100, 100)
    without_final = make_buffers(2, cfg, final=False)
    assert sorted(set(bufs) - set(without_final)) == ["final_gt", "final_obs", "final_state"]
    core.set_buffers(without_final, grid_dtype)
    for name, _dtype, _dims, required in _core.BATCH_BUFFERS:
        partial = dict(bufs)
        del partial[name]
        if required:
            with pytest.raises(ValueError, match=f"buffer '{name}' is required"):
                core.set_buffers(partial, grid_dtype)
        else:
            core.set_buffers(partial, grid_dtype)
