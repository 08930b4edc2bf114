"""The package's layering, checked on the source: nothing imports upward, nothing imports another
module's private names, and every ``python -m pas.<name>`` command is a thin hand-over.

Layers, low to high (``pas/__init__.py``):

0. ``pas.util``, ``pas.cli``, ``pas.config``, ``pas.resources`` (the shipped files)
1. ``pas._core``, ``pas.sim``
2. ``pas.eval.episodes``, ``pas.eval.metrics`` (the evaluation library)
3. ``pas.learn``
4. ``pas.eval`` command lines, ``pas.deploy``, ``pas.experiments``
5. the command shims ``pas/<name>.py`` and ``python -m pas`` (``pas/__main__.py``)

A module may import its own layer or a lower one. Within layer 4 the packages stay apart, except
that tools may use ``pas.eval.table`` / ``pas.eval.report`` (formatting) and ``pas.deploy.export``
(model files).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "python" / "pas"

LIBRARY_EVAL = {"pas.eval.episodes", "pas.eval.metrics"}
SHARED_TOOLS = {"pas.eval.table", "pas.eval.report", "pas.deploy.export", "pas.deploy.lcm_msgs"}


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer(name: str) -> int:
    parts = name.split(".")
    if len(parts) == 1:
        return 0  # the package itself
    top = parts[1]
    if top in ("util", "cli", "config", "resources"):
        return 0
    if top in ("_core", "sim"):
        return 1
    if top == "eval" and (name in LIBRARY_EVAL or any(name.startswith(m + ".") for m in
                                                       LIBRARY_EVAL)):
        return 2
    if top == "learn":
        return 3
    if top in ("eval", "deploy", "experiments"):
        return 4
    return 5  # pas/<name>.py command shims


def imports(path: Path):
    """(imported module, imported names, line) for every ``pas`` import in the file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "pas":
                    yield a.name, [], node.lineno
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and \
                node.module.split(".")[0] == "pas":
            names = [a.name for a in node.names]
            if node.module == "pas":  # from pas import _core / sim ...
                for n in names:
                    yield f"pas.{n}", [], node.lineno
            else:
                yield node.module, names, node.lineno


SOURCES = sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def test_sources_found():
    names = {module_name(p) for p in SOURCES}
    assert {"pas.learn.train", "pas.eval.evaluate", "pas.sim.envs", "pas.deploy.infer"} <= names


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: module_name(p))
def test_no_upward_or_private_imports(path):
    me = module_name(path)
    mine = layer(me)
    problems = []
    for target, names, line in imports(path):
        theirs = layer(target)
        same_package = target.split(".")[:2] == me.split(".")[:2]
        if theirs > mine:
            problems.append(f"line {line}: {me} (layer {mine}) imports {target} (layer {theirs})")
        elif theirs == 4 == mine and not same_package and target not in SHARED_TOOLS:
            problems.append(f"line {line}: {me} imports the sibling tool {target}")
        for n in names:
            if n.startswith("_") and target != "pas" and not same_package:
                problems.append(f"line {line}: {me} imports the private name {target}.{n}")
    assert not problems, "\n".join(problems)


def test_command_shims_only_hand_over():
    shims = [p for p in PKG.glob("*.py") if p.stem not in ("__init__", "__main__", "util", "cli", "resources")]
    assert len(shims) >= 12
    for p in shims:
        tree = ast.parse(p.read_text(encoding="utf-8"))
        body = [n for n in tree.body if not (isinstance(n, ast.Expr) and
                                             isinstance(n.value, ast.Constant))]
        kinds = [type(n).__name__ for n in body]
        assert kinds == ["ImportFrom", "ImportFrom", "If"], f"{p.name}: {kinds}"


MAX_FUNCTION_LINES = 120


def test_no_function_longer_than_the_limit():
    """Every function and method under python/pas fits on a screen or two (a 498-line training
    loop was the reason for this rule)."""
    long = []
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{module_name(path)}.{node.name}: {lines} lines")
    assert not long, "\n".join(long)
