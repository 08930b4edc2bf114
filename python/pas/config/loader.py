"""Strict YAML loading of overrides onto the schema, saving and hashing resolved configs.

YAML files in ``configs/`` hold overrides only. Loading is strict: unknown keys, wrong types,
duplicate keys and out-of-range values fail at start-up with the file and the key path, before any
work starts. The resolved configuration is saved beside every result and checkpoint.

YAML 1.1 pitfalls are closed off: only ``true``/``false`` are booleans (``off``, ``NO`` stay
strings and are then rejected where a bool is expected), and ``1e-3`` is a float.

Schema versions: ``save_config`` writes ``schema_version`` (``SCHEMA_VERSION``, 2) first; a file
without it is version 1. The options retired in version 2 (``schema.RETIRED``) are accepted only
at the value at which they did nothing, and dropped; any other value fails, naming the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import typing
from pathlib import Path
from typing import Any, Iterable

import yaml

from pas.config.schema import (MIXABLE_LAYOUTS, RETIRED, SCHEMA_VERSION, Config, ConfigError,
                               config_to_dict)
from pas.resources import find_data
from pas.util import atomic_write_bytes


# ---- strict YAML --------------------------------------------------------------------------------


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2-like scalars and duplicate-key detection."""


_StrictLoader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_StrictLoader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|false)$"),
                                    list("tf"))
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if not isinstance(key, (str, int, float, bool)) and key is not None:
            raise ConfigError(f"key at line {key_node.start_mark.line + 1} must be a plain "
                              f"scalar, got {type(key).__name__}")
        if key in seen:
            raise ConfigError(f"duplicate key '{key}' at line {key_node.start_mark.line + 1} "
                              f"(first at line {seen[key]})")
        seen[key] = key_node.start_mark.line + 1
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_yaml(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        data = yaml.load(text, Loader=_StrictLoader)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of overrides, "
                          f"got {type(data).__name__}")
    return data


# ---- typed merge --------------------------------------------------------------------------------


def _polygons(value: Any, where: str) -> tuple:
    """A list of polygons, each a list of [x, y] pairs of finite numbers, as tuples. The core
    checks the geometry (at least 3 vertices, counter-clockwise, simple, a playable scene)."""
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{where}: expected a list of polygons [[[x, y], ...], ...], "
                          f"got {value!r}")
    out = []
    for k, poly in enumerate(value):
        if not isinstance(poly, (list, tuple)):
            raise ConfigError(f"{where}[{k}]: expected a polygon, a list of [x, y] vertices, "
                              f"got {poly!r}")
        verts = []
        for i, v in enumerate(poly):
            ok = isinstance(v, (list, tuple)) and len(v) == 2 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
                for c in v)
            if not ok:
                raise ConfigError(f"{where}[{k}] vertex {i}: expected [x, y], two finite "
                                  f"numbers, got {v!r}")
            verts.append((float(v[0]), float(v[1])))
        out.append(tuple(verts))
    return tuple(out)


def _layout_mix(value: Any, choices: tuple, where: str):
    """A mix of layouts {layout: probability per episode} as the schema keeps it: the layouts
    with a probability above 0 in the order of `choices`; a mix of one layout is its name (the
    same config and hash as the name)."""
    example = "{corridor: 0.5, corner: 0.5}"
    if not isinstance(value, dict) or not value:
        raise ConfigError(f"{where}: expected one of {', '.join(choices)} or a mix of the wall "
                          f"layouts {{layout: probability per episode}}, e.g. {example}, "
                          f"got {value!r}")
    for name, p in value.items():
        if name not in MIXABLE_LAYOUTS:
            why = ("the open circle crossing is drawn apart, with keys of its own, and cannot be "
                   "mixed in" if name == "open" else "unknown layout")
            raise ConfigError(f"{where}.{name}: {why}; a mix takes the wall layouts "
                              f"{', '.join(MIXABLE_LAYOUTS)}, e.g. {example}")
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0 <= p <= 1:
            raise ConfigError(f"{where}.{name}: expected a probability in [0, 1], got {p!r}")
    total = math.fsum(value.values())
    if abs(total - 1) > 1e-9:
        raise ConfigError(f"{where}: the probabilities of a mix must sum to 1, got {total:g} "
                          f"({value!r})")
    mix = {name: float(value[name]) for name in choices if value.get(name, 0) > 0}
    return next(iter(mix)) if len(mix) == 1 else mix


def _coerce(value: Any, typ, f: dataclasses.Field, where: str):
    meta = f.metadata
    if meta.get("polygons"):
        return _polygons(value, where)
    if meta.get("mix") and not isinstance(value, str):
        return _layout_mix(value, meta["choices"], where)
    if meta.get("ranged") and isinstance(value, (list, tuple)):
        # A per-episode range [lo, hi] of a scalar field; [v, v] is the single value v.
        if len(value) != 2:
            raise ConfigError(f"{where}: expected a value or a range [lo, hi], got {value!r}")
        scalar = dataclasses.field(metadata={**meta, "ranged": False})
        lo, hi = (_coerce(v, typ, scalar, f"{where}[{i}]") for i, v in enumerate(value))
        if hi < lo:
            raise ConfigError(f"{where}: a range [lo, hi] needs lo <= hi, got {value!r}")
        return lo if lo == hi else (lo, hi)
    origin = typing.get_origin(typ)
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        out = value
    elif typ is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                isinstance(value, float) and not value.is_integer()):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        out = int(value)
    elif typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        try:
            out = float(value)
        except OverflowError:
            raise ConfigError(f"{where}: out of range, got {value!r}") from None
        if not math.isfinite(out):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
    elif typ is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        out = value
    elif typ is tuple or origin is tuple:
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError(f"{where}: expected a non-empty list, got {value!r}")
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else ()
        elem = type(default[0]) if default else float
        out = tuple(_coerce(v, elem, dataclasses.field(metadata={}), f"{where}[{i}]")
                    for i, v in enumerate(value))
    else:
        raise ConfigError(f"{where}: unsupported field type {typ}")
    if meta.get("choices") and out not in meta["choices"]:
        raise ConfigError(f"{where}: must be one of {', '.join(meta['choices'])}, got {out!r}")
    if isinstance(out, (int, float)) and not isinstance(out, bool):
        lo, hi = meta.get("lo"), meta.get("hi")
        if lo is not None and (out < lo or (meta.get("lo_open") and out == lo)):
            raise ConfigError(f"{where}: must be {'>' if meta.get('lo_open') else '>='} {lo}, "
                              f"got {out!r}")
        if hi is not None and out > hi:
            raise ConfigError(f"{where}: must be <= {hi}, got {out!r}")
    return out


def merge_overrides(obj, data: dict, where: str):
    """Returns a copy of dataclass `obj` with the overrides in `data` applied, strictly."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or 'config'}: expected a mapping, got {data!r}")
    hints = typing.get_type_hints(type(obj))
    fields = {f.name: f for f in dataclasses.fields(obj)}
    changes = {}
    for key, value in data.items():
        path = f"{where}.{key}" if where else str(key)
        if key not in fields:
            close = [n for n in fields if n.split("_")[0] == str(key).split("_")[0]]
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ConfigError(f"{path}: unknown key{hint}")
        typ = hints[key]
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            changes[key] = merge_overrides(current, value, path)
        else:
            changes[key] = _coerce(value, typ, fields[key], path)
    return dataclasses.replace(obj, **changes)


def _cross_checks(cfg: Config) -> None:
    s = cfg.env.scenario
    if s.human_radius_max < s.human_radius_min:
        raise ConfigError("env.scenario.human_radius_max: must be >= human_radius_min")
    if s.human_speed_max < s.human_speed_min:
        raise ConfigError("env.scenario.human_speed_max: must be >= human_speed_min")
    if s.min_start_goal_dist >= s.start_half_width * math.sqrt(2):
        raise ConfigError("env.scenario.min_start_goal_dist: must be < start_half_width * sqrt(2)")
    if cfg.env.laser.range_max <= cfg.env.laser.range_min:
        raise ConfigError("env.laser.range_max: must be > range_min")
    if cfg.env.grid_source == "analytic" and cfg.env.detector != type(cfg.env.detector)():
        raise ConfigError("env.detector: faults need env.grid_source 'scan' (the analytic "
                          "builder paints the humans it finds itself)")
    if cfg.env.grid_source == "analytic" and cfg.env.has_walls():
        raise ConfigError(f"env.scenario.layout: walls (layout '{s.layout_text()}' or obstacles) "
                          "need env.grid_source 'scan' (the analytic builder knows disks only)")
    room = 2 * (max(s.robot_radius, s.human_radius_max) + s.spawn_gap)
    for layout, key in (("corridor", "corridor_width"), ("corner", "corner_arm_width")):
        width = getattr(s, key)  # every layout of a mix must leave the room
        if layout in s.layouts() and (min(width) if isinstance(width, tuple) else width) <= room:
            raise ConfigError(f"env.scenario.{key}: must be > 2 (max(robot_radius, "
                              f"human_radius_max) + spawn_gap) = {room:g} m, so that the robot "
                              f"and a human fit side by side, got {width!r}")
    if not 1 <= len(cfg.model.channels) <= 8:
        raise ConfigError("model.channels: one entry per conv block, 1 to 8 (paper: 5 blocks "
                          "for 100 cells; 4 for 50)")
    seq_len = cfg.ppo.seq_len or cfg.ppo.num_steps
    if cfg.ppo.num_steps % seq_len:
        raise ConfigError(f"ppo.seq_len: must divide ppo.num_steps ({cfg.ppo.num_steps}) or be 0")
    sequences = cfg.ppo.num_envs * (cfg.ppo.num_steps // seq_len)
    if sequences % cfg.ppo.num_minibatches:
        raise ConfigError(f"ppo.num_minibatches: must divide the {sequences} sequences per "
                          "rollout (ppo.num_envs x ppo.num_steps / ppo.seq_len)")
    if cfg.ppo.anneal_knee_frac < 1.0:
        if not cfg.ppo.anneal_lr:
            raise ConfigError("ppo.anneal_knee_frac: must be 1 unless ppo.anneal_lr is true "
                              "(the knee shapes the decay)")
        if cfg.ppo.anneal_knee_lr > cfg.ppo.learning_rate:
            raise ConfigError("ppo.anneal_knee_lr: must be <= ppo.learning_rate (the schedule "
                              "decays)")
    lo, hi = cfg.eval.is_thresholds if len(cfg.eval.is_thresholds) == 2 else (1, 0)
    if not 0 <= lo <= hi <= 1:
        raise ConfigError("eval.is_thresholds: must be two values 0 <= lo <= hi <= 1")


def parse_override(text: str) -> dict:
    if "=" not in text:
        raise ConfigError(f"override '{text}': expected key.path=value")
    key, raw = text.split("=", 1)
    try:
        value = yaml.load(raw, Loader=_StrictLoader) if raw.strip() else ""
    except yaml.YAMLError as e:
        raise ConfigError(f"override '{text}': bad value: {e}") from None
    except RecursionError:
        raise ConfigError(f"override '{key}': nested too deeply") from None
    out: dict = {}
    node = out
    parts = key.strip().split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return out


def _same(value, inert) -> bool:
    if isinstance(inert, bool) or isinstance(value, bool):
        return value is inert
    if isinstance(inert, (int, float)):
        return isinstance(value, (int, float)) and value == inert
    return value == inert


def upgrade(data: dict) -> dict:
    """`data` (a file's or an override's mapping) as the current schema reads it: without
    ``schema_version`` and without the retired options, which must be at their inert value."""
    if not isinstance(data, dict):
        return data
    data = dict(data)
    version = data.pop("schema_version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or \
            not 1 <= version <= SCHEMA_VERSION:
        raise ConfigError(f"schema_version: this pas reads versions 1 to {SCHEMA_VERSION}, "
                          f"got {version!r}")
    for dotted, inert in RETIRED.items():
        section, key = dotted.split(".")
        node = data.get(section)
        if not isinstance(node, dict) or key not in node:
            continue
        if not _same(node[key], inert):
            raise ConfigError(f"{dotted}: retired in schema version 2 (an experiment never "
                              f"adopted); only its inert value {yaml.safe_dump(inert).split()[0]}"
                              f" is accepted, got {node[key]!r}: remove the key")
        node = dict(node)
        del node[key]
        data[section] = node
    return data


def config_from_dict(data: dict, where: str = "", base: Config | None = None) -> Config:
    cfg = merge_overrides(base or Config(), upgrade(data), where)
    _cross_checks(cfg)
    return cfg


def load_config(paths: Iterable[str | os.PathLike] = (), overrides: Iterable[str] = (),
                base: Config | None = None) -> Config:
    """Defaults (or ``base``, e.g. a checkpoint's config), then each YAML file of overrides in
    order, then ``key.path=value`` overrides."""
    cfg = base or Config()
    for p in paths:
        path = find_data(p)  # as given, else among the shipped presets (pas.resources)
        data = read_yaml(path)
        try:
            cfg = merge_overrides(cfg, upgrade(data), "")
        except ConfigError as e:
            raise ConfigError(f"{path}: {e}") from None
    for text in overrides:
        try:
            cfg = merge_overrides(cfg, upgrade(parse_override(text)), "")
        except ConfigError as e:
            raise ConfigError(f"command line: {e}") from None
    _cross_checks(cfg)
    return cfg




# Sections added after results were made with this schema: left out of the hash while at their
# defaults, so a config that does not use them keeps its hash (a sweep still resumes its runs).
HASH_OMITS_AT_DEFAULT = ("env.detector", "ppo.rl_trains_encoder", "model.rl_features",
                         "model.action_dist", "env.scenario.robot_visible", "pretrain.init",
                         "model.state_frame", "ppo.imitation", "ppo.imitation_coef",
                         "ppo.imitation_frac", "env.scenario.layout",
                         "env.scenario.corridor_width", "env.scenario.corridor_length",
                         "env.scenario.corner_arm_width", "env.scenario.corner_arm_length",
                         "env.scenario.wall_thickness", "env.scenario.layout_angle",
                         "env.scenario.layout_mirror", "env.scenario.obstacles",
                         "model.prior", "env.tracker", "model.shield",
                         "robot_orca.responsibility")


def config_hash(cfg: Config) -> str:
    """sha256 of the canonical JSON of the resolved config (see HASH_OMITS_AT_DEFAULT)."""
    d = config_to_dict(cfg)
    defaults = config_to_dict(Config())
    for path in HASH_OMITS_AT_DEFAULT:
        *parents, key = path.split(".")
        section, default = d, defaults
        for p in parents:
            section, default = section[p], default[p]
        if section[key] == default[key]:
            del section[key]
    blob = json.dumps(d, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()


def save_config(cfg: Config, path: str | os.PathLike) -> None:
    """The resolved config as YAML, ``schema_version`` first."""
    data = {"schema_version": SCHEMA_VERSION, **config_to_dict(cfg)}
    text = "# resolved configuration (pas)\n" + yaml.safe_dump(data, sort_keys=False)
    atomic_write_bytes(path, text.encode())
