"""One typed source of every default: env, robot ORCA, models, PPO, pre-training, evaluation.

YAML files in ``configs/`` hold overrides only. Loading is strict: unknown keys, wrong types,
duplicate keys and out-of-range values fail at start-up with the file and the key path, before any
work starts. The resolved configuration is saved beside every result and checkpoint.

YAML 1.1 pitfalls are closed off: only ``true``/``false`` are booleans (``off``, ``NO`` stay
strings and are then rejected where a bool is expected), and ``1e-3`` is a float.

Usage::

    cfg = load_config(["configs/pas_vae.yaml"], overrides=["ppo.total_steps=20000"])
    save_config(cfg, out_dir / "config.yaml")
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import tempfile
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import yaml

__all__ = [
    "ConfigError",
    "ScenarioConfig",
    "LaserConfig",
    "GridConfig",
    "EnvConfig",
    "RobotOrcaConfig",
    "ModelConfig",
    "PPOConfig",
    "PretrainConfig",
    "EvalConfig",
    "TrainConfig",
    "Config",
    "load_config",
    "save_config",
    "config_to_dict",
    "config_from_dict",
    "config_hash",
    "METHODS",
]


class ConfigError(ValueError):
    """A configuration value or file is invalid; the message names the file and key path."""


def _f(default, doc: str, *, lo=None, hi=None, lo_open=False, choices=None):
    """A dataclass field with its documentation and valid range."""
    meta = {"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices}
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda: tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


# ---- environment --------------------------------------------------------------------------------


@dataclass
class ScenarioConfig:
    """The circle-crossing scenario (SPEC section 2). Lengths in m, times in s, angles in rad."""

    time_step: float = _f(0.25, "simulation and control period [s]", lo=0, lo_open=True)
    max_steps: int = _f(200, "episode limit in steps (50 s); reaching it truncates", lo=1,
                        hi=1_000_000)
    num_humans: int = _f(6, "humans in the crowd", lo=0, hi=1000)
    human_radius_min: float = _f(0.3, "human radius ~ U[min, max) [m]", lo=0, lo_open=True)
    human_radius_max: float = _f(0.4, "see human_radius_min [m]", lo=0, lo_open=True)
    human_speed_min: float = _f(0.5, "human preferred speed ~ U[min, max) [m/s]", lo=0)
    human_speed_max: float = _f(1.5, "see human_speed_min [m/s]", lo=0)
    circle_radius: float = _f(4.0, "radius of the human start/goal circle [m]", lo=0, lo_open=True)
    spawn_noise: float = _f(1.0, "start/goal noise ~ U[-n, n)^2 [m]", lo=0)
    spawn_gap: float = _f(0.25, "extra clearance between spawns and goals [m]", lo=0)
    orca_neighbor_dist: float = _f(10.0, "human ORCA neighbour distance [m]", lo=0)
    orca_time_horizon: float = _f(5.0, "human ORCA time horizon [s]", lo=0, lo_open=True)
    orca_time_horizon_obst: float = _f(5.0, "human ORCA obstacle horizon [s]", lo=0, lo_open=True)
    orca_radius_pad: float = _f(0.01, "ORCA radius = radius + pad + safety space [m]", lo=0)
    orca_safety_space: float = _f(0.15, "human ORCA safety space [m]", lo=0)
    kinematics: str = _f("holonomic", "robot kinematics", choices=("holonomic", "unicycle"))
    robot_radius: float = _f(0.3, "robot radius [m]", lo=0, lo_open=True)
    robot_max_speed: float = _f(2.0, "robot speed limit [m/s]", lo=0, lo_open=True)
    robot_max_accel: float = _f(1.0, "holonomic acceleration limit [m/s^2]", lo=0, lo_open=True)
    unicycle_max_dv: float = _f(0.1, "unicycle |dv| per step [m/s]", lo=0, lo_open=True)
    unicycle_max_dtheta: float = _f(0.25, "unicycle |dtheta| per step [rad]", lo=0, lo_open=True)
    start_half_width: float = _f(5.0, "robot start ~ U[-w, w)^2 [m]", lo=0, lo_open=True)
    min_start_goal_dist: float = _f(6.0, "minimum robot start-goal distance [m]", lo=0)
    success_reward: float = _f(10.0, "reward on reaching the goal")
    collision_penalty: float = _f(-5.0, "reward on collision")
    discomfort_dist: float = _f(0.25, "surface gap below which the robot is too close [m]", lo=0)
    discomfort_penalty_factor: float = _f(10.0, "discomfort reward = factor * dt * (d_min - dist)")
    progress_factor: float = _f(2.0, "progress reward = factor * (d_goal(t-1) - d_goal(t))")
    spin_penalty: float = _f(0.0, "unicycle: reward -= spin_penalty * dtheta^2", lo=0)
    back_penalty: float = _f(0.0, "unicycle: reward -= back_penalty * |v| when v < 0", lo=0)


@dataclass
class LaserConfig:
    """The simulated 2D laser (RPLIDAR A3-like), REP-117 conventions."""

    num_beams: int = _f(1440, "beams per scan", lo=1, hi=1 << 20)
    fov: float = _f(2 * math.pi, "angular field of view [rad]", lo=0, hi=2 * math.pi + 1e-9,
                    lo_open=True)
    range_min: float = _f(0.0, "shorter returns are invalid [m]", lo=0)
    range_max: float = _f(25.0, "no return beyond this [m]", lo=0, lo_open=True)


@dataclass
class GridConfig:
    """Robot-centred occupancy grids (SPEC section 3)."""

    size: int = _f(100, "cells per side", lo=8, hi=1024)
    resolution: float = _f(0.1, "cell edge [m]", lo=0, lo_open=True)
    fov_radius: float = _f(3.0, "visible range of the observation grid [m]", lo=0)
    heading_aligned: bool = _f(False, "rotate the grids with the robot heading (paper: false)")


@dataclass
class EnvConfig:
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    laser: LaserConfig = field(default_factory=LaserConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    grid_source: str = _f("scan", "how O_t is built: laser ray casting or exact analytic shadows",
                          choices=("scan", "analytic"))
    obs_frames: int = _f(4, "T_O: stacked observation grids, oldest first", lo=1, hi=64)
    gt_frames: int = _f(1, "stacked ground-truth grids (4 for the Seq-GT methods)", lo=1, hi=64)
    grid_dtype: str = _f("uint8", "grid buffers: uint8 codes (value*2) or float16 values",
                         choices=("uint8", "float16"))
    num_threads: int = _f(1, "C++ worker threads stepping the batch", lo=1, hi=256)


@dataclass
class RobotOrcaConfig:
    """The model-based robot (gt-orca, obs-orca and pre-training data collection).

    Defaults: the humans' own ORCA settings (10 m, 5 s, 5 s, safety space 0.15 m), so the robot
    avoids the way the crowd does; preferred speed = the robot's speed limit (2 m/s), the
    fastest honest baseline. See docs/decisions.md.
    """

    neighbor_dist: float = _f(10.0, "neighbour distance [m]", lo=0)
    max_neighbors: int = _f(10, "most humans considered", lo=0)
    time_horizon: float = _f(5.0, "time horizon [s]", lo=0, lo_open=True)
    time_horizon_obst: float = _f(5.0, "obstacle time horizon [s]", lo=0, lo_open=True)
    safety_space: float = _f(0.15, "added to every radius in the robot's ORCA [m]", lo=0)
    pref_speed: float = _f(2.0, "preferred speed towards the goal [m/s]", lo=0)


# ---- learning -----------------------------------------------------------------------------------

METHODS = ("gt-orca", "obs-orca", "obs-fe", "gt-fe", "seq-obs-fe", "seq-gt-fe", "pas-vae",
           "seq-gt-vae")


@dataclass
class ModelConfig:
    """Networks of SPEC section 4 (upstream sizes)."""

    encoder: str = _f("vae", "grid encoder: PaS VAE encoder or plain CNN", choices=("vae", "cnn"))
    grid_input: str = _f("obs", "grids fed to the encoder: observation O_t or ground truth G_t",
                         choices=("obs", "gt"))
    sequence: bool = _f(True, "feed the 4-frame stack (true) or the current frame only")
    channels: tuple = _f((32, 64, 128, 64, 32), "conv channels of the 5 encoder blocks")
    latent_dim: int = _f(128, "latent / feature size", lo=1)
    state_embed: int = _f(16, "robot-state embedding size", lo=1)
    rnn_input: int = _f(64, "size of the layer before the GRU", lo=1)
    rnn_hidden: int = _f(128, "GRU hidden size", lo=1)
    actor_hidden: int = _f(128, "actor MLP width", lo=1)
    critic_hidden: tuple = _f((128, 32), "critic MLP widths")
    init_log_std: float = _f(0.0, "initial state-independent log-std of the actions")
    privileged_critic: bool = _f(False, "the critic also reads the frozen GT-VAE's mean latent "
                                 "of the current ground-truth grid G_t, every human visible or "
                                 "not (ours, not in the paper; VAE methods): an asymmetric "
                                 "actor-critic for training only, the actor and what is "
                                 "deployed read the observation alone")


@dataclass
class PPOConfig:
    """Recurrent PPO (upstream values)."""

    num_envs: int = _f(12, "parallel envs", lo=1)
    num_steps: int = _f(30, "rollout length per env and update", lo=1)
    update_epochs: int = _f(5, "PPO epochs per update", lo=1)
    num_minibatches: int = _f(2, "minibatches of whole-env sequences per epoch", lo=1)
    clip_coef: float = _f(0.2, "PPO ratio clip (also on the value)", lo=0)
    clip_vloss: bool = _f(True, "clip the value loss")
    vf_coef: float = _f(0.5, "value loss weight", lo=0)
    ent_coef: float = _f(0.0, "entropy bonus weight", lo=0)
    gamma: float = _f(0.99, "discount", lo=0, hi=1)
    gae_lambda: float = _f(0.95, "GAE lambda", lo=0, hi=1)
    learning_rate: float = _f(1e-5, "Adam learning rate", lo=0, lo_open=True)
    adam_eps: float = _f(1e-5, "Adam epsilon", lo=0, lo_open=True)
    max_grad_norm: float = _f(0.5, "gradient clip (global norm)", lo=0, lo_open=True)
    norm_adv: bool = _f(True, "normalise advantages over the rollout")
    target_kl: float = _f(0.0, "end an update's epochs early when a minibatch's approximate KL "
                          "to the rollout policy exceeds 1.5 x this (0 = off, paper)", lo=0)
    total_steps: int = _f(15_000_000, "env steps to train for", lo=1)
    pas_coef: float = _f(1.0 / 180.0, "weight of the PaS loss ||z_G - z_O||^2 (element mean); "
                         "1/180 matches upstream's mean-then-divide-by-batch", lo=0)
    kl_coef: float = _f(0.00025, "weight of the PaS encoder's KL term", lo=0)
    est_coef: float = _f(0.0, "weight of the estimation loss ||G_t - decode(z_O)||^2", lo=0)
    encoder_epochs: int = _f(0, "PPO epochs per update that re-run the grid encoder, so the RL "
                             "and auxiliary losses train it; the other epochs reuse the latents "
                             "drawn while acting (encoder untouched, ~4x cheaper on CPU); "
                             "0 = every epoch (paper)", lo=0)
    refresh_latents: bool = _f(False, "with encoder_epochs > 0: after the encoder's last epoch, "
                               "refresh its BatchNorm statistics and recompute the stored "
                               "latents (same noise) with the updated encoder, so the later "
                               "epochs fit the GRU and heads to the features the next rollout "
                               "acts on (ours)")
    norm_refresh_stride: int = _f(1, "the encoder's BatchNorm statistics are refreshed after "
                                  "each update from every k-th rollout step of every env "
                                  "(1 = the whole rollout)", lo=1)
    gt_vae: str = _f("", "GT-VAE checkpoint file (required by the vae encoder); relative paths "
                     "are looked up beside the run's config.yaml first, then from the cwd")
    anneal_lr: bool = _f(False, "decay the learning rate linearly to 0 over total_steps "
                         "(upstream: constant)")
    anneal_knee_frac: float = _f(1.0, "with anneal_lr: the decay is piecewise linear, from "
                                 "learning_rate to anneal_knee_lr at this fraction of the "
                                 "updates, then to 0 at the last (ours; 1 = one straight line "
                                 "to 0)", lo=0, lo_open=True, hi=1)
    anneal_knee_lr: float = _f(0.0, "learning rate at the knee of anneal_knee_frac", lo=0)
    teacher: str = _f("none", "privileged teacher whose velocity command the policy's action "
                      "mean is pulled towards (ours, not in the paper): the ORCA robot that sees "
                      "every human, or only the detected ones; it labels the states the policy "
                      "itself visits", choices=("none", "gt-orca", "obs-orca"))
    teacher_coef: float = _f(0.0, "initial weight of the teacher loss: mean over frames of "
                             "||action mean - teacher command||^2 [(m/s)^2]", lo=0)
    teacher_decay_steps: int = _f(0, "the teacher weight falls linearly from teacher_coef to 0 "
                                  "at this env step (0 = constant)", lo=0)
    bootstrap_timeouts: bool = _f(True, "a timeout (the 200-step limit) is a truncation: its "
                                  "return continues with V(final observation) (SPEC, ours); "
                                  "false = upstream CrowdNav, where a timeout ends the episode "
                                  "like a collision, with nothing after it")
    time_penalty: float = _f(0.0, "subtracted from the reward of every training step (ours, not "
                             "in the paper, whose reward makes a timeout cost nothing): a "
                             "robot that stops and hovers pays it until the time limit; "
                             "evaluation, validation and the logged episode returns use the "
                             "paper's reward", lo=0)
    log_std_schedule: str = _f("learned", "the action log-std: 'learned' (a parameter trained "
                               "by PPO, the paper) or 'linear' (ours: not trained, moved "
                               "linearly from model.init_log_std at the first update to "
                               "ppo.final_log_std at the last)", choices=("learned", "linear"))
    final_log_std: float = _f(-1.2, "log-std at the last update with log_std_schedule: linear "
                              "(-1.2: 0.30 m/s)")
    encoder_init: str = _f("", "PaS encoder weights to start from: a python -m "
                           "pas.pretrain_encoder checkpoint (ours, not in the paper, whose encoder "
                           "starts random); relative paths beside the run's config.yaml first, "
                           "then from the cwd; '' = random")
    freeze_encoder: bool = _f(False, "keep the grid encoder fixed (ours): no RL, PaS or KL "
                              "gradient and no BatchNorm refresh reaches it, every PPO epoch "
                              "reuses the latents acted on; needs ppo.encoder_init (or "
                              "--init-from) so that it is not random")
    norm_reward: bool = _f(False, "divide every training reward by the running std of the "
                           "per-env discounted return (ours, not in the paper; reward scaling "
                           "as in gymnasium's NormalizeReward): the critic learns returns of "
                           "order 1; logged returns, validation and evaluation are unscaled")


@dataclass
class PretrainConfig:
    """GT-VAE pre-training (upstream schedule)."""

    train_episodes: int = _f(1000, "ORCA-driven episodes for training", lo=1)
    val_episodes: int = _f(100, "episodes for validation", lo=1)
    test_episodes: int = _f(200, "episodes for testing", lo=1)
    train_seed_base: int = _f(100_000, "first seed of the training episodes", lo=0)
    val_seed_base: int = _f(200_000, "first seed of the validation episodes", lo=0)
    test_seed_base: int = _f(300_000, "first seed of the test episodes", lo=0)
    epochs: int = _f(300, "passes over the training frames", lo=1)
    batch_size: int = _f(16, "minibatch size", lo=1)
    learning_rate: float = _f(1e-3, "Adam learning rate", lo=0, lo_open=True)
    weight_decay: float = _f(1e-5, "Adam weight decay", lo=0)
    kl_coef: float = _f(0.00025, "weight of the KL term of the ELBO", lo=0)
    driver: str = _f("gt-orca", "robot policy driving the collection episodes",
                     choices=("gt-orca", "obs-orca"))


@dataclass
class EvalConfig:
    episodes: int = _f(500, "test episodes (seeds seed_base ...)", lo=1)
    seed_base: int = _f(1000, "first test seed", lo=0)
    num_envs: int = _f(50, "envs stepped together", lo=1)
    val_episodes: int = _f(100, "validation episodes during training", lo=1)
    val_seed_base: int = _f(0, "first validation seed", lo=0)
    is_thresholds: tuple = _f((0.4, 0.6), "decoded estimate: <= lo free, >= hi occupied")


@dataclass
class TrainConfig:
    seed: int = _f(0, "torch / numpy seed", lo=0)
    train_seed_base: int = _f(2000, "first training episode seed", lo=0)
    device: str = _f("auto", "auto (CUDA when present), cpu or cuda", choices=("auto", "cpu", "cuda"))
    torch_threads: int = _f(0, "torch intra-op threads; 0 = as many as the machine has", lo=0)
    log_interval: int = _f(10, "updates between log lines", lo=1)
    val_interval: int = _f(400, "updates between validations and checkpoints", lo=1)
    checkpoint_interval: int = _f(100, "updates between resumable checkpoints", lo=1)
    max_nonfinite: int = _f(10, "abort after this many optimiser steps in a row with a "
                            "non-finite loss or gradient (each one is skipped)", lo=1)
    keep_top: int = _f(0, "also keep the weights of the k best validations (ties: the later) "
                       "in top/, the candidates that python -m pas.select re-validates on more "
                       "episodes; 0 = best.pt only", lo=0)
    ema_decay: float = _f(0.0, "validate, keep and ship an exponential moving average of the "
                          "weights, updated after every PPO update with this decay (ours; "
                          "0 = off: the trained weights themselves, as the paper); training "
                          "itself always acts with the trained weights", lo=0, hi=0.9999)


@dataclass
class Config:
    """Everything one run needs. ``method`` picks the row of the paper's table."""

    method: str = _f("pas-vae", "method", choices=METHODS)
    env: EnvConfig = field(default_factory=EnvConfig)
    robot_orca: RobotOrcaConfig = field(default_factory=RobotOrcaConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def env_params(self) -> dict:
        """The nested dict the compiled core takes (everything but Python-side knobs)."""
        d = config_to_dict(self.env)
        d.pop("grid_dtype")
        d.pop("num_threads")
        return d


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


def _read_yaml(path: Path) -> dict:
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


def _coerce(value: Any, typ, f: dataclasses.Field, where: str):
    meta = f.metadata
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


def _merge(obj, data: dict, where: str):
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
            changes[key] = _merge(current, value, path)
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
    if len(cfg.model.channels) != 5:
        raise ConfigError("model.channels: the encoder has exactly 5 blocks")
    if cfg.ppo.num_envs % cfg.ppo.num_minibatches:
        raise ConfigError("ppo.num_minibatches: must divide ppo.num_envs (minibatches are whole "
                          "env sequences)")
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


def _parse_override(text: str) -> dict:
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


def config_from_dict(data: dict, where: str = "", base: Config | None = None) -> Config:
    cfg = _merge(base or Config(), data, where)
    _cross_checks(cfg)
    return cfg


def load_config(paths: Iterable[str | os.PathLike] = (), overrides: Iterable[str] = (),
                base: Config | None = None) -> Config:
    """Defaults (or ``base``, e.g. a checkpoint's config), then each YAML file of overrides in
    order, then ``key.path=value`` overrides."""
    cfg = base or Config()
    for p in paths:
        path = Path(p)
        data = _read_yaml(path)
        try:
            cfg = _merge(cfg, data, "")
        except ConfigError as e:
            raise ConfigError(f"{path}: {e}") from None
    for text in overrides:
        try:
            cfg = _merge(cfg, _parse_override(text), "")
        except ConfigError as e:
            raise ConfigError(f"command line: {e}") from None
    _cross_checks(cfg)
    return cfg


def config_to_dict(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = config_to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def config_hash(cfg: Config) -> str:
    """sha256 of the canonical JSON of the resolved config."""
    blob = json.dumps(config_to_dict(cfg), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()


def default_file_mode() -> int:
    """0o666 minus the process umask: the mode ``open()`` would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Writes `data` to `path` so that readers see the old file or the whole new one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, default_file_mode())  # mkstemp makes 0600; results are for everyone
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def save_config(cfg: Config, path: str | os.PathLike) -> None:
    text = "# resolved configuration (pas)\n" + yaml.safe_dump(config_to_dict(cfg), sort_keys=False)
    atomic_write_bytes(path, text.encode())
