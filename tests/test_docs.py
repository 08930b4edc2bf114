"""The user docs agree with the code: the configuration reference is the schema's own text."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pas.config import Config, reference
from pas.config.__main__ import main

ROOT = Path(__file__).resolve().parents[1]
REGENERATE = "PYTHONPATH=python python -m pas.config --markdown > docs/configuration.md"


def test_configuration_reference_is_generated_from_the_schema():
    committed = (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")
    assert committed == reference.markdown_reference(), (
        f"docs/configuration.md is out of date with python/pas/config/schema.py; "
        f"regenerate it: {REGENERATE}")


def test_reference_lists_every_schema_field_once():
    def leaves(obj, prefix=""):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                yield from leaves(value, f"{prefix}{f.name}.")
            else:
                yield prefix + f.name

    text = reference.markdown_reference()
    for key in leaves(Config()):
        assert text.count(f"| `{key}` |") == 1, key


def test_python_m_pas_config_prints_the_reference(capsys):
    assert main(["--markdown"]) == 0
    assert capsys.readouterr().out == reference.markdown_reference()
