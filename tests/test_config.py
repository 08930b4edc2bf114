"""Strict config loading (RELIABILITY.md, config row): every failure names the file and key path."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from pas.config import (Config, ConfigError, config_from_dict, config_hash, config_to_dict,
                        load_config, save_config)
from pas.util import atomic_write_bytes

REPO = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, text: str, name: str = "cfg.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_defaults_are_the_paper_scenario():
    cfg = load_config()
    s = cfg.env.scenario
    assert (s.time_step, s.max_steps, s.num_humans) == (0.25, 200, 6)
    assert (s.robot_radius, s.robot_max_speed, s.robot_max_accel) == (0.3, 2.0, 1.0)
    assert cfg.env.laser.num_beams == 1440 and cfg.env.grid.fov_radius == 3.0
    assert (cfg.eval.episodes, cfg.eval.seed_base) == (500, 1000)
    assert cfg.eval.is_thresholds == (0.4, 0.6)


def test_unknown_key_names_file_and_key_path(tmp_path):
    p = write(tmp_path, "env:\n  scenario:\n    num_humanz: 4\n")
    with pytest.raises(ConfigError) as e:
        load_config([p])
    msg = str(e.value)
    assert str(p) in msg and "env.scenario.num_humanz" in msg and "unknown key" in msg
    assert "num_humans" in msg  # the hint


def test_unknown_section(tmp_path):
    p = write(tmp_path, "enviroment:\n  grid: {size: 50}\n")
    with pytest.raises(ConfigError, match="enviroment: unknown key"):
        load_config([p])


@pytest.mark.parametrize("text, where, what", [
    ("env:\n  scenario:\n    num_humans: many\n", "env.scenario.num_humans", "integer"),
    ("env:\n  scenario:\n    num_humans: 2.5\n", "env.scenario.num_humans", "integer"),
    ("env:\n  scenario:\n    num_humans: true\n", "env.scenario.num_humans", "integer"),
    ("ppo:\n  learning_rate: fast\n", "ppo.learning_rate", "number"),
    ("ppo:\n  gt_vae: 3\n", "ppo.gt_vae", "string"),
    ("model:\n  channels: 32\n", "model.channels", "list"),
    ("model:\n  channels: [8, 16, x, 32, 16]\n", "model.channels[2]", "integer"),
    ("env:\n  scenario: 5\n", "env.scenario", "mapping"),
    ("ppo:\n  learning_rate: .nan\n", "ppo.learning_rate", "finite"),
])
def test_wrong_type_names_file_and_key_path(tmp_path, text, where, what):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_config([p])
    msg = str(e.value)
    assert str(p) in msg and where in msg and what in msg


def test_duplicate_key_fails_with_file_key_and_lines(tmp_path):
    p = write(tmp_path, "ppo:\n  num_envs: 12\n  clip_coef: 0.1\n  num_envs: 6\n")
    with pytest.raises(ConfigError) as e:
        load_config([p])
    msg = str(e.value)
    assert str(p) in msg and "duplicate key 'num_envs'" in msg
    assert "line 4" in msg and "line 2" in msg


@pytest.mark.parametrize("text, where, bound", [
    ("env:\n  scenario:\n    time_step: 0\n", "env.scenario.time_step", "> 0"),
    ("env:\n  scenario:\n    num_humans: -1\n", "env.scenario.num_humans", ">= 0"),
    ("ppo:\n  gamma: 1.5\n", "ppo.gamma", "<= 1"),
    ("env:\n  grid_source: magic\n", "env.grid_source", "one of scan, analytic"),
    ("method: pas-vea\n", "method", "one of"),
])
def test_out_of_range_names_file_and_key_path(tmp_path, text, where, bound):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_config([p])
    msg = str(e.value)
    assert str(p) in msg and where in msg and bound in msg


def test_cross_checks():
    with pytest.raises(ConfigError, match="env.scenario.human_radius_max"):
        load_config([], ["env.scenario.human_radius_max=0.2"])
    with pytest.raises(ConfigError, match="eval.is_thresholds"):
        load_config([], ["eval.is_thresholds=[0.7, 0.3]"])
    with pytest.raises(ConfigError,
                       match="anneal_knee_frac: must be 1 unless ppo.anneal_lr is true"):
        load_config([], ["ppo.anneal_knee_frac=0.75"])
    with pytest.raises(ConfigError, match="anneal_knee_lr: must be <= ppo.learning_rate"):
        load_config([], ["ppo.anneal_lr=true", "ppo.anneal_knee_frac=0.75",
                         "ppo.anneal_knee_lr=1e-3"])
    with pytest.raises(ConfigError, match="anneal_knee_frac"):
        load_config([], ["ppo.anneal_knee_frac=0"])
    with pytest.raises(ConfigError, match=r"ppo.seq_len: must divide ppo.num_steps \(30\)"):
        load_config([], ["ppo.seq_len=7"])
    with pytest.raises(ConfigError, match="must divide the 36 sequences"):
        load_config([], ["ppo.seq_len=10", "ppo.num_minibatches=5"])
    assert load_config([], ["ppo.seq_len=10", "ppo.num_minibatches=6"]).ppo.seq_len == 10


def test_exponent_without_dot_is_a_float(tmp_path):
    p = write(tmp_path, "ppo:\n  learning_rate: 1e-3\npretrain:\n  learning_rate: 3E-4\n")
    cfg = load_config([p])
    assert cfg.ppo.learning_rate == pytest.approx(1e-3)
    assert isinstance(cfg.ppo.learning_rate, float)
    assert cfg.pretrain.learning_rate == pytest.approx(3e-4)


def test_integer_written_as_float_exponent(tmp_path):
    p = write(tmp_path, "ppo:\n  total_steps: 2e6\n")
    assert load_config([p]).ppo.total_steps == 2_000_000


@pytest.mark.parametrize("word", ["off", "on", "no", "yes", "NO", "Off", "y"])
def test_yaml11_words_are_not_bools(tmp_path, word):
    p = write(tmp_path, f"env:\n  grid:\n    heading_aligned: {word}\n")
    with pytest.raises(ConfigError) as e:
        load_config([p])
    msg = str(e.value)
    assert str(p) in msg and "env.grid.heading_aligned" in msg and "true or false" in msg


def test_true_false_are_bools(tmp_path):
    p = write(tmp_path, "env:\n  grid:\n    heading_aligned: true\nppo:\n  clip_vloss: false\n")
    cfg = load_config([p])
    assert cfg.env.grid.heading_aligned is True and cfg.ppo.clip_vloss is False


def test_empty_file_means_no_overrides(tmp_path):
    p = write(tmp_path, "")
    q = write(tmp_path, "# only a comment\n", "comment.yaml")
    assert config_to_dict(load_config([p, q])) == config_to_dict(Config())


def test_top_level_must_be_a_mapping(tmp_path):
    p = write(tmp_path, "- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_config([p])


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml: cannot read"):
        load_config([tmp_path / "nope.yaml"])
    p = write(tmp_path, "ppo: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config([p])


def test_files_apply_in_order_then_set_overrides(tmp_path):
    a = write(tmp_path, "env:\n  scenario:\n    num_humans: 4\nppo:\n  num_envs: 6\n", "a.yaml")
    b = write(tmp_path, "env:\n  scenario:\n    num_humans: 8\n", "b.yaml")
    cfg = load_config([a, b], ["ppo.learning_rate=3e-4", "env.grid.heading_aligned=true",
                               "model.channels=[8, 16, 32, 32, 16]", "method=gt-orca"])
    assert cfg.env.scenario.num_humans == 8
    assert cfg.ppo.num_envs == 6
    assert cfg.ppo.learning_rate == pytest.approx(3e-4)
    assert cfg.env.grid.heading_aligned is True
    assert cfg.model.channels == (8, 16, 32, 32, 16)
    assert cfg.method == "gt-orca"


@pytest.mark.parametrize("override, what", [
    ("env.scenario.num_humanz=3", "env.scenario.num_humanz: unknown key"),
    ("env.grid.heading_aligned=off", "env.grid.heading_aligned"),
    ("ppo.gamma=2", "ppo.gamma"),
    ("ppo.gamma", "expected key.path=value"),
])
def test_bad_set_override_names_command_line(override, what):
    with pytest.raises(ConfigError) as e:
        load_config([], [override])
    assert "command line" in str(e.value) and what in str(e.value)


def test_base_config_is_overridden(tmp_path):
    base = load_config([], ["env.scenario.num_humans=3", "method=obs-fe"])
    p = write(tmp_path, "ppo:\n  num_envs: 4\n")
    cfg = load_config([p], ["eval.episodes=7"], base=base)
    assert (cfg.env.scenario.num_humans, cfg.method, cfg.ppo.num_envs, cfg.eval.episodes) == \
        (3, "obs-fe", 4, 7)


def test_save_and_reload_round_trip(tmp_path):
    cfg = load_config([], ["env.scenario.num_humans=4", "ppo.learning_rate=2e-5"])
    out = tmp_path / "resolved.yaml"
    save_config(cfg, out)
    again = load_config([out])
    assert config_to_dict(again) == config_to_dict(cfg)
    assert config_hash(again) == config_hash(cfg)
    assert config_hash(again) != config_hash(Config())


def test_atomic_write_leaves_no_temporary_and_readable_mode(tmp_path):
    p = tmp_path / "x.json"
    atomic_write_bytes(p, b"{}")
    assert p.read_bytes() == b"{}"
    assert [f.name for f in tmp_path.iterdir()] == ["x.json"]
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


def test_preset_files(tmp_path):
    from pas.sim.envs import TURTLEBOT_OVERRIDES
    turtle = load_config([REPO / "configs" / "turtlebot.yaml"])
    assert config_to_dict(turtle) == config_to_dict(config_from_dict(TURTLEBOT_OVERRIDES))
    assert turtle.env.scenario.kinematics == "unicycle"
    paper = load_config([REPO / "configs" / "paper.yaml"])
    assert config_to_dict(paper) == config_to_dict(Config())


# ---- schema versions and retired options --------------------------------------------------------

ROOT = Path(__file__).resolve().parents[1]


def test_save_config_writes_the_schema_version_first_and_loads_back(tmp_path):
    from pas.config import SCHEMA_VERSION
    cfg = load_config([], ["ppo.gamma=0.995"])
    save_config(cfg, tmp_path / "c.yaml")
    lines = [ln for ln in (tmp_path / "c.yaml").read_text().splitlines()
             if not ln.startswith("#")]
    assert lines[0] == f"schema_version: {SCHEMA_VERSION}" and SCHEMA_VERSION == 2
    assert config_to_dict(load_config([tmp_path / "c.yaml"])) == config_to_dict(cfg)


@pytest.mark.parametrize("version", [0, 3, "2", True])
def test_unknown_schema_versions_are_refused(tmp_path, version):
    with pytest.raises(ConfigError, match="schema_version"):
        load_config([write(tmp_path, f"schema_version: {version!r}\n".replace("'", '"'))])


def test_retired_options_load_only_at_their_inert_value(tmp_path):
    from pas.config.schema import RETIRED
    import yaml
    for dotted, inert in RETIRED.items():
        section, key = dotted.split(".")
        p = write(tmp_path, yaml.safe_dump({section: {key: inert}}))
        assert config_to_dict(load_config([p])) == config_to_dict(Config()), dotted
        assert config_to_dict(load_config([], [f"{dotted}={yaml.safe_dump(inert).split()[0]}"])) \
            == config_to_dict(Config())
    p = write(tmp_path, "ppo:\n  teacher: gt-orca\n")
    with pytest.raises(ConfigError) as e:
        load_config([p])
    msg = str(e.value)
    assert str(p) in msg and "ppo.teacher: retired in schema version 2" in msg and "none" in msg
    with pytest.raises(ConfigError, match="train.ema_decay: retired in schema version 2.*0.0"):
        load_config([], ["train.ema_decay=0.99"])
    with pytest.raises(ConfigError, match="model.privileged_critic: retired"):
        config_from_dict({"model": {"privileged_critic": True}})


def _committed_configs() -> list[Path]:
    found = sorted((ROOT / "configs").glob("*.yaml"))
    results = ROOT / "docs" / "results"
    found += sorted(p for p in results.rglob("*.yaml")
                    if p.name == "config.yaml" or p.name.endswith(".config.yaml"))
    return found


def test_every_committed_config_loads():
    """configs/, the shipped policy's config and every result's resolved config (version 1
    files included) load; one that used a retired option at another value is refused with
    the retired message, nothing else."""
    paths = _committed_configs()
    assert ROOT / "docs" / "results" / "pas_vae" / "config.yaml" in paths
    refused = []
    for p in paths:
        try:
            load_config([p])
        except ConfigError as e:
            assert "retired in schema version 2" in str(e), (p, str(e))
            refused.append(p)
    assert ROOT / "docs" / "results" / "pas_vae" / "config.yaml" not in refused
    assert not [p for p in refused if p.parent == ROOT / "configs"]
