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

from pas.config.loader import (config_from_dict, config_hash, load_config,
                               merge_overrides, parse_override, read_yaml, save_config)
from pas.config.schema import (METHODS, SCHEMA_VERSION, Config, ConfigError, DetectorConfig,
                               EnvConfig, EvalConfig, GridConfig, LaserConfig, ModelConfig,
                               PPOConfig, PretrainConfig, RobotOrcaConfig, ScenarioConfig,
                               TrainConfig, config_to_dict)

__all__ = [
    "ConfigError", "ScenarioConfig", "LaserConfig", "GridConfig", "DetectorConfig", "EnvConfig",
    "RobotOrcaConfig", "ModelConfig", "PPOConfig", "PretrainConfig", "EvalConfig", "TrainConfig",
    "Config",
    "load_config", "save_config", "config_to_dict", "config_from_dict", "config_hash", "METHODS",
    "SCHEMA_VERSION", "merge_overrides", "parse_override", "read_yaml",
]
