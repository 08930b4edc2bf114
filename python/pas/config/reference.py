"""The configuration reference, generated from the schema (``docs/configuration.md``).

Every field of :class:`pas.config.schema.Config` with its key path, type, default, valid range or
choices and documentation, as markdown. ``python -m pas.config --markdown`` prints it;
``tests/test_docs.py`` checks that the committed page is this text.
"""

from __future__ import annotations

import dataclasses
import textwrap

from pas.config.schema import SCHEMA_VERSION, Config

HEADER = """\
# Configuration reference

Generated from `python/pas/config/schema.py` (schema version {version}); do not edit by hand.
Regenerate with

```bash
PYTHONPATH=python python -m pas.config --markdown > docs/configuration.md
```

Every default lives in the schema. The files in `configs/` hold overrides only, and
`--config FILE` (repeatable, later files win) and `--set key.path=value` apply them in order.
Loading is strict: an unknown key, a wrong type or a value out of range stops the command at
start-up with the file and the key path. Each run and result saves its resolved configuration
beside it (`config.yaml`). A range `(a, b]` excludes a and includes b.
"""


def _value(v) -> str:
    """A default as it is written in YAML."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        text = f"{v:.6g}" if float(f"{v:.6g}") == v else repr(v)
        return text if any(c in text for c in ".eni") else text + ".0"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def _range(meta: dict) -> str:
    if meta.get("choices"):
        return ", ".join(f"`{c}`" for c in meta["choices"])
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is None and hi is None:
        return ""
    if hi is None:
        return ("> " if meta.get("lo_open") else ">= ") + _value(lo)
    if lo is None:
        return "<= " + _value(hi)
    return ("(" if meta.get("lo_open") else "[") + f"{_value(lo)}, {_value(hi)}]"


def _default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory()


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("``", "`").replace("|", "\\|")


def _sections(cls, prefix: str):
    """(key path of the section, its class, [its leaf fields]) in schema order, depth first."""
    leaves = [f for f in dataclasses.fields(cls) if not dataclasses.is_dataclass(_default(f))]
    out = [(prefix, cls, leaves)] if leaves else []
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(_default(f)):
            out += _sections(type(_default(f)), f"{prefix}{f.name}.")
    return out


def markdown_reference() -> str:
    """The whole reference page as markdown (ends with one newline)."""
    lines = [HEADER.format(version=SCHEMA_VERSION)]
    for prefix, cls, leaves in _sections(Config, ""):
        title = f"`{prefix.rstrip('.')}`" if prefix else "Top level"
        lines.append(f"## {title}\n")
        doc = (cls.__doc__ or "").strip()
        if doc and not doc.startswith(cls.__name__ + "("):
            lines.append(textwrap.fill(" ".join(doc.split()).replace("``", "`"), 100) + "\n")
        lines.append("| key | type | default | range | meaning |")
        lines.append("|---|---|---|---|---|")
        for f in leaves:
            meta = f.metadata
            typ = f"{f.type} or [lo, hi]" if f.metadata.get("ranged") else f.type
            if meta.get("mix"):
                typ = f"{f.type} or {{{f.name}: probability}}"
            lines.append(f"| `{prefix}{f.name}` | {typ} | `{_value(_default(f))}` | "
                         f"{_cell(_range(meta))} | {_cell(meta.get('doc', ''))} |")
        lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"
