"""Experiment sweeps: every method x several seeds as Ray tasks, local by default, or on a cluster.

    python -m pas.sweep --config configs/sweeps/paper.yaml --out runs/sweep_paper
    python -m pas.sweep --config configs/sweeps/quick.yaml --out runs/sweep_quick \\
        --set budget.total_steps=20000 --set seeds=[0,1]          # smaller than the preset
    python -m pas.sweep --config configs/sweeps/paper.yaml --out /shared/sweep --address HEAD:6379

The sweep file (strict YAML, see ``configs/sweeps/paper.yaml`` and docs/sweeps.md) lists the rows
(methods, each with its config file(s) and overrides), the seeds, the budget (training steps, test
episodes), the shared GT-VAE (pre-trained once per sweep, or a given checkpoint) and the resources
of one run. Every (row, seed) is one Ray task (``num_cpus`` / ``num_gpus`` from the file) that
trains with ``python -m pas.train`` (learned rows), with ``budget.select_episodes`` > 0 picks
the run's checkpoint with ``python -m pas.select`` on that many episodes (part of the result's
config hash), evaluates on the test seeds with ``python -m pas.evaluate`` and writes
``OUT/<row>/seed_<k>/``:

``result.json``
    the evaluation JSON plus a ``sweep`` section (budget, steps trained, attempts, wall time,
    config hash); written atomically and only at the very end: a run is done iff it exists.
``run_config.yaml``, ``train/`` (the pas.train run folder: ``latest.pt``, ``best.pt``,
``progress.csv``, ...), ``eval/``, ``logs/``, ``attempts.jsonl``
    the work in progress beside it.

Fault tolerance: a run that fails (non-zero exit, a killed worker, a lost node) is retried by Ray
up to ``--max-retries`` times; a retry passes ``--resume`` to pas.train when ``train/latest.pt``
exists, so it goes on from the last checkpoint. A re-started sweep skips every run that has a
``result.json`` made with the same resolved config (and refuses to mix one made with another).
At the end ``OUT/report.md`` is written (``python -m pas.report OUT``).

Without ``--address`` a local Ray is started on this machine (bound to 127.0.0.1, no dashboard,
``--num-cpus`` CPUs); with ``--address`` the sweep joins that cluster (OUT and the GT-VAE
checkpoint must then be on a file system every node sees, at the same path).

Fault injection for tests: ``PAS_SWEEP_FAIL_ONCE=row/seed_k[,row/seed_k...]`` kills that run's
first attempt (pas.train gets SIGKILL once its first checkpoint exists, like a preempted node).
"""

from __future__ import annotations

import argparse
import copy
import datetime as _dt
import hashlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from pas.config import (METHODS, Config, ConfigError, merge_overrides, parse_override, read_yaml,
                        config_hash, config_to_dict, load_config, save_config)
from pas.resources import current_clone, data_dir, find_data
from pas.util import atomic_write_bytes

__all__ = ["SweepError", "load_sweep", "plan_runs", "submission_order", "run_one", "pretrain_gt_vae",
           "main"]

ORCA_METHODS = ("gt-orca", "obs-orca")
FAIL_ONCE_ENV = "PAS_SWEEP_FAIL_ONCE"
PYTHON_DIR = Path(__file__).resolve().parents[2]  # the folder that holds the pas package


class SweepError(ConfigError):
    """A sweep file, an argument or the state of the output folder is invalid."""


# ---- the sweep file -----------------------------------------------------------------------------

# Allowed keys per section. Values: a checker (value, where) -> normalised value.


def _int(lo=None):
    def check(v, where):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (
                isinstance(v, float) and not v.is_integer()):
            raise SweepError(f"{where}: expected an integer, got {v!r}")
        v = int(v)
        if lo is not None and v < lo:
            raise SweepError(f"{where}: must be >= {lo}, got {v}")
        return v
    return check


def _num(lo=0.0, lo_open=False):
    def check(v, where):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SweepError(f"{where}: expected a number, got {v!r}")
        if v < lo or (lo_open and v == lo):
            raise SweepError(f"{where}: must be {'>' if lo_open else '>='} {lo}, got {v!r}")
        return float(v)
    return check


def _str(v, where):
    if not isinstance(v, str) or not v:
        raise SweepError(f"{where}: expected a non-empty string, got {v!r}")
    return v


def _str_list(v, where):
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not v:
        raise SweepError(f"{where}: expected a file name or a non-empty list of them, got {v!r}")
    return [_str(x, f"{where}[{i}]") for i, x in enumerate(v)]


def _seeds(v, where):
    if not isinstance(v, list) or not v:
        raise SweepError(f"{where}: expected a non-empty list of integer seeds, got {v!r}")
    out = [_int(0)(x, f"{where}[{i}]") for i, x in enumerate(v)]
    if len(set(out)) != len(out):
        raise SweepError(f"{where}: seeds must be distinct, got {out}")
    return out


def _mapping(v, where):
    """Config overrides: a (nested) mapping; dotted keys (``ppo.learning_rate: 1e-4``) expand."""
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise SweepError(f"{where}: expected a mapping of config overrides, got {v!r}")
    out: dict = {}
    for key, value in v.items():
        if not isinstance(key, str):
            raise SweepError(f"{where}: keys must be strings, got {key!r}")
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SweepError(f"{where}.{key}: clashes with another override")
        if isinstance(value, dict):
            nested = _mapping(value, f"{where}.{key}")
            node[parts[-1]] = _deep_merge(node.get(parts[-1], {}), nested)
        else:
            node[parts[-1]] = value
    return out


def _section(schema):
    def check(v, where):
        if v is None:
            v = {}
        if not isinstance(v, dict):
            raise SweepError(f"{where}: expected a mapping, got {v!r}")
        out = {}
        for key, value in v.items():
            if key not in schema:
                raise SweepError(f"{where}.{key}: unknown key (allowed: {', '.join(schema)})")
            out[key] = schema[key](value, f"{where}.{key}")
        return out
    return check


RESOURCES = {"num_cpus": _num(lo_open=True), "num_gpus": _num()}
BUDGET = {"total_steps": _int(1), "eval_episodes": _int(1), "select_episodes": _int(0)}
EVAL = {"num_envs": _int(1), "seed_base": _int(0), "is_stride": _int(0)}
GT_VAE = {"config": _str_list, "overrides": _mapping, "checkpoint": _str,
          "resources": _section(RESOURCES)}
ROW = {"method": _str, "config": _str_list, "overrides": _mapping, "seeds": _seeds,
       "resources": _section(RESOURCES)}


def _rows(v, where):
    if not isinstance(v, dict) or not v:
        raise SweepError(f"{where}: expected a mapping of rows (row name: settings)")
    out = {}
    for name, row in v.items():
        if not isinstance(name, str) or not name or "/" in name or name.startswith(".") or (
                name in ("gt_vae",)):
            raise SweepError(f"{where}: bad row name {name!r} (it names a folder)")
        out[name] = _section(ROW)(row, f"{where}.{name}")
        method = out[name].setdefault("method", name)
        if method not in METHODS:
            raise SweepError(f"{where}.{name}.method: must be one of {', '.join(METHODS)}, "
                             f"got {method!r} (name the row after its method or set method:)")
        if method not in ORCA_METHODS and "config" not in out[name]:
            raise SweepError(f"{where}.{name}.config: a learned method needs its config file(s)")
    return out


TOP = {"name": _str, "seeds": _seeds, "budget": _section(BUDGET), "eval": _section(EVAL),
       "resources": _section(RESOURCES), "max_retries": _int(0), "gt_vae": _section(GT_VAE),
       "overrides": _mapping, "methods": _rows}
REQUIRED = ("seeds", "budget", "methods")


def _deep_merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_sweep(path: str | os.PathLike, sets: list[str] = ()) -> dict:
    """Reads and validates a sweep file (as given, else a shipped one: pas.resources);
    ``sets`` are ``key.path=value`` overrides of it."""
    path = find_data(path)
    try:
        data = read_yaml(path)
    except ConfigError as e:
        raise SweepError(str(e)) from None
    for text in sets:
        try:
            data = _deep_merge(data, parse_override(text))
        except ConfigError as e:
            raise SweepError(f"command line: {e}") from None
    try:
        sweep = _section(TOP)(data, "")
        for key in REQUIRED:
            if key not in sweep:
                raise SweepError(f"{key}: required")
        budget = sweep["budget"]
        if "eval_episodes" not in budget:
            raise SweepError("budget.eval_episodes: required")
        gv = sweep.get("gt_vae")
        if gv is not None and ("config" in gv) == ("checkpoint" in gv):
            raise SweepError("gt_vae: give exactly one of config (pre-train once per sweep) or "
                             "checkpoint (an existing gt_vae.pt)")
        if gv is not None and "checkpoint" in gv and ("overrides" in gv or "resources" in gv):
            raise SweepError("gt_vae: overrides and resources only go with config")
    except SweepError as e:
        msg = str(e)
        raise SweepError(f"{path}: {msg[1:] if msg.startswith('.') else msg}") from None
    sweep.setdefault("name", path.stem)
    sweep.setdefault("eval", {})
    sweep.setdefault("resources", {})
    sweep["source"] = str(path)
    return sweep


# ---- planning -----------------------------------------------------------------------------------


def _find(name: str, sweep_file: Path) -> Path:
    """A file named in a sweep file, relative to: the current folder, the sweep file's folder,
    the clone that holds the sweep file, then pas's shipped files (``configs/...``)."""
    p = Path(name)
    for cand in _candidates(p, sweep_file):
        if cand.is_file():
            return cand.resolve()
    raise SweepError(f"{sweep_file}: file {name} not found (relative paths are looked up in the "
                     f"current folder, beside the sweep file, in the clone that holds it, and "
                     f"among pas's shipped presets)")


def _candidates(p: Path, sweep_file: Path) -> list[Path]:
    if p.is_absolute():
        return [p]
    clone = current_clone(sweep_file.resolve().parent)
    return [p, sweep_file.parent / p, *([clone / p] if clone is not None else []), data_dir() / p]


def _resolve(files: list[Path], layers: list[tuple[str, dict]], sweep_file: Path,
             where: str = "") -> Config:
    try:
        cfg = load_config(files)
    except ConfigError as e:
        raise SweepError(f"{sweep_file}: {e}") from None
    for layer, data in layers:
        try:
            cfg = merge_overrides(cfg, data, layer)
        except ConfigError as e:
            raise SweepError(f"{sweep_file}: {e}") from None
    try:
        return load_config([], [], base=cfg)  # the cross checks
    except ConfigError as e:
        raise SweepError(f"{sweep_file}: {where + ': ' if where else ''}{e}") from None


def _resources(sweep: dict, section: dict | None) -> dict:
    res = {"num_cpus": 1.0, "num_gpus": 0.0}
    res.update(sweep.get("resources", {}))
    res.update((section or {}).get("resources", {}))
    return res


def _checkpoint_shape(path: Path):
    try:
        import torch
        ck = torch.load(path, map_location="cpu", weights_only=True)
        return tuple(ck.get("channels", ())), ck.get("latent_dim")
    except Exception as e:  # noqa: BLE001 - a clear message beats a traceback
        raise SweepError(f"gt_vae.checkpoint {path}: cannot read: {e}") from None


def _only_seeds(specs: list[dict], arg: str) -> list[dict]:
    """The runs of `specs` whose seed is in the comma-separated `arg` (--seeds)."""
    try:
        want = {int(v) for v in arg.split(",") if v.strip()}
    except ValueError:
        raise SweepError(f"--seeds: {arg!r}: expected comma-separated integers, e.g. 0,2") from None
    planned = {s["seed"] for s in specs}
    if not want or want - planned:
        what = ", ".join(map(str, sorted(want - planned))) or repr(arg)
        raise SweepError(f"--seeds: {what} not planned (planned seeds: "
                         f"{', '.join(map(str, sorted(planned)))})")
    return [s for s in specs if s["seed"] in want]


def plan_runs(sweep: dict, out: Path, rows: list[str] | None = None,
              fail_once: str = "") -> tuple[dict | None, list[dict]]:
    """(GT-VAE job or None, run specs): every config resolved and checked before any work."""
    src = Path(sweep["source"])
    out = out.resolve()
    names = list(sweep["methods"])
    if rows:
        bad = [r for r in rows if r not in sweep["methods"]]
        if bad:
            raise SweepError(f"--rows: {', '.join(bad)} not in {src} (rows: {', '.join(names)})")
        names = [n for n in names if n in rows]
    injected = {s.strip() for s in fail_once.split(",") if s.strip()}

    gv, gt_vae_job, gt_vae_path, gt_vae_shape = sweep.get("gt_vae"), None, None, None
    if gv and "checkpoint" in gv:
        gt_vae_path = next((c.resolve() for c in _candidates(Path(gv["checkpoint"]), src)
                            if c.is_file()), Path(gv["checkpoint"]).resolve())
        if not gt_vae_path.is_file():
            raise SweepError(f"{src}: gt_vae.checkpoint: {gv['checkpoint']} does not exist")
    elif gv:
        files = [_find(f, src) for f in gv["config"]]
        cfg = _resolve(files, [("gt_vae.overrides", gv.get("overrides", {}))], src, "gt_vae")
        d = out / "gt_vae"
        gt_vae_path = d / "pretrain" / "gt_vae.pt"
        gt_vae_shape = (tuple(cfg.model.channels), cfg.model.latent_dim)
        gt_vae_job = {"dir": str(d), "out": str(d / "pretrain"), "config": config_to_dict(cfg),
                      "config_hash": config_hash(cfg), "checkpoint": str(gt_vae_path),
                      "resources": _resources(sweep, gv), "pythonpath": str(PYTHON_DIR)}

    budget, ev = sweep["budget"], sweep["eval"]
    specs, shapes, digests = [], {}, {}
    for name in names:
        row = sweep["methods"][name]
        method = row["method"]
        learned = method not in ORCA_METHODS
        files = [_find(f, src) for f in row.get("config", [])]
        layers = [("budget", {**({"ppo": {"total_steps": budget["total_steps"]}}
                                 if "total_steps" in budget else {}),
                              "eval": {"episodes": budget["eval_episodes"],
                                       **({"seed_base": ev["seed_base"]} if "seed_base" in ev
                                          else {}),
                                       **({"num_envs": ev["num_envs"]} if "num_envs" in ev
                                          else {})}}),
                  ("overrides", sweep.get("overrides", {})),
                  (f"methods.{name}.overrides", row.get("overrides", {})),
                  (f"methods.{name}.method", {"method": method})]
        named = [m for m in (read_yaml(f).get("method") for f in files) if m is not None]
        if named and method not in named:  # e.g. gt_fe.yaml on the obs-fe row: a mistake
            raise SweepError(f"{src}: methods.{name}: its config files are for method "
                             f"{', '.join(sorted(set(named)))}, not {method}")
        vae = False
        for seed in row.get("seeds", sweep["seeds"]):
            seed_layers = layers + [(f"methods.{name}.seeds", {"train": {"seed": seed}})]
            cfg = _resolve(files, seed_layers, src, f"methods.{name}")
            vae = learned and cfg.model.encoder == "vae"
            if vae:
                if gt_vae_path is not None:  # the sweep's GT-VAE replaces the files' ppo.gt_vae
                    ck = gt_vae_path
                elif cfg.ppo.gt_vae:
                    ck = Path(cfg.ppo.gt_vae).resolve()
                    if not ck.is_file():
                        raise SweepError(f"{src}: methods.{name}: ppo.gt_vae {cfg.ppo.gt_vae} "
                                         f"does not exist (or add a gt_vae section)")
                else:
                    raise SweepError(f"{src}: methods.{name}: method {method} needs a GT-VAE: "
                                     f"add a gt_vae section (config or checkpoint)")
                cfg = merge_overrides(cfg, {"ppo": {"gt_vae": str(ck)}}, "")
                if ck not in shapes:
                    shapes[ck] = gt_vae_shape if gt_vae_job is not None else _checkpoint_shape(ck)
                if shapes[ck] != (tuple(cfg.model.channels), cfg.model.latent_dim):
                    raise SweepError(
                        f"{src}: methods.{name}: model.channels {list(cfg.model.channels)} / "
                        f"latent_dim {cfg.model.latent_dim} do not match the GT-VAE's "
                        f"{list(shapes[ck][0])} / {shapes[ck][1]} ({ck})")
            res = _resources(sweep, row)
            key = f"{name}/seed_{seed}"
            select = budget.get("select_episodes", 0) if learned else 0
            if vae and gt_vae_job is None:
                # an existing GT-VAE counts by its contents, not its path: the same sweep from
                # another clone (or a copy of the file) keeps its finished results
                digest = digests.setdefault(ck, _file_digest(ck))
                chash = config_hash(merge_overrides(cfg, {"ppo": {"gt_vae": digest}}, ""))
            else:
                chash = config_hash(cfg)
            if select:  # the selection is part of what made the result
                chash = hashlib.sha256(f"{chash} select {select}".encode()).hexdigest()
            specs.append({
                "row": name, "method": method, "seed": seed, "key": key, "learned": learned,
                "needs_gt_vae": vae and gt_vae_job is not None,
                "dir": str(out / name / f"seed_{seed}"), "config": config_to_dict(cfg),
                "config_hash": chash, "total_steps": cfg.ppo.total_steps,
                "select_episodes": select,
                "eval_episodes": cfg.eval.episodes, "is_stride": ev.get("is_stride", 1),
                "resources": res, "fail_once": key in injected, "pythonpath": str(PYTHON_DIR),
                "sweep": sweep["name"],
            })
    if gt_vae_job is not None and not any(s["needs_gt_vae"] for s in specs):
        gt_vae_job = None
    return gt_vae_job, specs


def _file_digest(path: Path) -> str:
    return "sha256:" + hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def run_state(spec: dict) -> str:
    """'done' (result.json with this config), 'todo', or raises on a result made otherwise."""
    d = Path(spec["dir"])
    res = _read_json(d / "result.json")
    if res is not None:
        made = res.get("sweep", {}).get("config_hash")
        if made != spec["config_hash"]:
            raise SweepError(f"{d / 'result.json'} was made with another config (hash "
                             f"{str(made)[:12]}, this sweep {spec['config_hash'][:12]}); move "
                             f"the folder away or use another --out: results of different "
                             f"configs are never mixed")
        return "done"
    if (d / "result.json").exists():
        raise SweepError(f"{d / 'result.json'}: unreadable; remove it to re-run")
    prev = _read_json(d / "run.json")
    if prev is not None and prev.get("config_hash") != spec["config_hash"]:
        raise SweepError(f"{d}: work in progress of another config (run.json hash "
                         f"{str(prev.get('config_hash'))[:12]}); remove the folder or use "
                         f"another --out")
    return "todo"


# ---- one run (executed inside a Ray worker) -----------------------------------------------------


class RunFailed(RuntimeError):
    pass


def _prctl():
    try:
        import ctypes
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def _die_with_parent(prctl) -> Any:
    """Linux: the child gets SIGKILL when the Ray worker that started it dies, so a retry never
    races an orphan writing to the same folder. prctl is looked up in the parent: the child of a
    multi-threaded process only makes the system call."""
    if prctl is None:
        return None

    def pre_exec():  # pragma: no cover - runs in the child
        prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    return pre_exec


def _child_env(spec: dict, threads: int) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [spec["pythonpath"]] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[k] = str(threads)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _call(cmd: list[str], log: Path, env: dict, kill_when: Path | None = None) -> None:
    """Runs cmd with its output in `log`; raises RunFailed on a non-zero exit. With `kill_when`
    the child gets SIGKILL as soon as that file exists (fault injection: a preempted run)."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "ab") as fh:
        fh.write(f"\n$ {' '.join(cmd)}\n".encode())
        fh.flush()
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                stdin=subprocess.DEVNULL,
                                preexec_fn=_die_with_parent(_prctl()))
        try:
            while proc.poll() is None:
                if kill_when is not None and kill_when.exists():
                    proc.send_signal(signal.SIGKILL)
                    proc.wait()
                    fh.write(b"\n[pas.sweep] fault injection: killed after the first checkpoint\n")
                    raise RunFailed(f"injected failure: {cmd[2]} killed (see {log})")
                time.sleep(0.2)
        except BaseException:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            raise
    if proc.returncode != 0:
        tail = log.read_text(errors="replace").strip().splitlines()[-8:]
        raise RunFailed(f"{cmd[2]} exited with {proc.returncode} (log {log}):\n  "
                        + "\n  ".join(tail))


def _append_jsonl(path: Path, record: dict) -> None:
    with open(path, "a") as fh:
        fh.write(json.dumps(record) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def _attempts(path: Path) -> list[dict]:
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (OSError, ValueError):
        return []


def _last_progress(csv_path: Path) -> dict:
    import csv
    try:
        with open(csv_path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        return {}
    return rows[-1] if rows else {}


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _write_config(cfg_dict: dict, path: Path) -> None:
    from pas.config import config_from_dict
    save_config(config_from_dict(cfg_dict), path)


def run_one(spec: dict, gt_vae: dict | None = None) -> dict:
    """Trains (learned rows), evaluates and writes result.json; safe to call again after a
    failure at any point (it resumes from ``train/latest.pt``). Returns a short summary."""
    d = Path(spec["dir"])
    d.mkdir(parents=True, exist_ok=True)
    done = _read_json(d / "result.json")
    if done is not None and done.get("sweep", {}).get("config_hash") == spec["config_hash"]:
        return {"key": spec["key"], "skipped": True, **_summary(done)}
    if gt_vae is not None and not Path(gt_vae["checkpoint"]).is_file():
        raise RunFailed(f"GT-VAE checkpoint {gt_vae['checkpoint']} missing")
    attempts_file = d / "attempts.jsonl"
    attempt = len([a for a in _attempts(attempts_file) if a.get("event") == "start"]) + 1
    atomic_write_bytes(d / "run.json", json.dumps(
        {k: spec[k] for k in ("key", "row", "method", "seed", "config_hash", "total_steps",
                              "eval_episodes", "resources", "sweep")}, indent=2).encode())
    cfg_file = d / "run_config.yaml"
    if not cfg_file.is_file():
        _write_config(spec["config"], cfg_file)
    train_dir, logs, eval_dir = d / "train", d / "logs", d / "eval"
    eval_dir.mkdir(exist_ok=True)
    resume = spec["learned"] and (train_dir / "latest.pt").is_file()
    _append_jsonl(attempts_file, {"event": "start", "attempt": attempt, "resume": resume,
                                  "host": socket.gethostname(), "pid": os.getpid(),
                                  "time": _now()})
    threads = max(1, int(spec["resources"]["num_cpus"]))
    env = _child_env(spec, threads)
    py = sys.executable
    inject = spec.get("fail_once") and attempt == 1
    t0 = time.perf_counter()
    try:
        if spec["learned"]:
            cmd = [py, "-m", "pas.train", "--config", str(cfg_file), "--out", str(train_dir)]
            if resume:
                cmd.append("--resume")
            if spec["config"]["train"]["torch_threads"] == 0:  # 0 = all cores: not under Ray
                cmd += ["--set", f"train.torch_threads={threads}"]
            _call(cmd, logs / f"attempt_{attempt}.train.log", env,
                  kill_when=train_dir / "latest.pt" if inject else None)
            t_train = time.perf_counter() - t0
            if spec.get("select_episodes"):  # installs the winner as train/best.pt
                _call([py, "-m", "pas.select", "--run", str(train_dir), "--episodes",
                       str(spec["select_episodes"]), "--threads", str(threads)],
                      logs / f"attempt_{attempt}.select.log", env)
            ev = ["--checkpoint", str(train_dir)]
        else:
            t_train = 0.0
            ev = ["--method", spec["method"], "--config", str(cfg_file)]
        test_json = eval_dir / "test.json"
        cmd = [py, "-m", "pas.evaluate", *ev, "--episodes", str(spec["eval_episodes"]),
               "--num-envs", str(spec["config"]["eval"]["num_envs"]),
               "--seed-base", str(spec["config"]["eval"]["seed_base"]),
               "--out", str(test_json), "--quiet"]
        cmd += ["--no-is"] if spec["is_stride"] == 0 else ["--is-stride", str(spec["is_stride"])]
        _call(cmd, logs / f"attempt_{attempt}.eval.log", env)
        if inject and not spec["learned"]:
            raise RunFailed("injected failure after the evaluation (before result.json)")
        result = json.loads(test_json.read_text())
        prog = _last_progress(train_dir / "progress.csv") if spec["learned"] else {}
        ckpt = next((n for n in ("best.pt", "latest.pt") if (train_dir / n).is_file()), None)
        history = _attempts(attempts_file)
        result["sweep"] = {
            "row": spec["row"], "method": spec["method"], "seed": spec["seed"],
            "sweep": spec["sweep"], "learned": spec["learned"],
            "total_steps": spec["total_steps"] if spec["learned"] else 0,
            "train_steps": int(float(prog.get("global_step", 0) or 0)),
            "train_wall_time_s": float(prog.get("wall_time", 0) or 0),
            "eval_episodes": result.get("episodes"),
            "attempts": attempt,
            "resumed": any(a.get("resume") for a in history if a.get("event") == "start"),
            "wall_time_s": time.perf_counter() - t0,
            "last_attempt_train_s": t_train,
            "select_episodes": spec.get("select_episodes", 0),
            "checkpoint": f"train/{ckpt}" if ckpt else None,
            "config_file": cfg_file.name, "config_hash": spec["config_hash"],
            "resources": spec["resources"], "host": socket.gethostname(), "finished": _now(),
        }
        atomic_write_bytes(d / "result.json", (json.dumps(result, indent=2) + "\n").encode())
    except BaseException as e:
        _append_jsonl(attempts_file, {"event": "failed", "attempt": attempt, "time": _now(),
                                      "error": f"{type(e).__name__}: {e}"[:2000]})
        raise
    _append_jsonl(attempts_file, {"event": "done", "attempt": attempt, "time": _now()})
    return {"key": spec["key"], "skipped": False, **_summary(result)}


def _summary(result: dict) -> dict:
    s = result.get("sweep", {})
    return {"success_rate": result.get("success_rate"),
            "collision_rate": result.get("collision_rate"), "attempts": s.get("attempts"),
            "wall_time_s": s.get("wall_time_s"), "train_steps": s.get("train_steps")}


def pretrain_gt_vae(job: dict) -> dict:
    """The shared GT-VAE, once per sweep: ``OUT/gt_vae/pretrain/gt_vae.pt``; done iff
    ``OUT/gt_vae/result.json`` (written last) names the same config."""
    d = Path(job["dir"])
    d.mkdir(parents=True, exist_ok=True)
    done = _read_json(d / "result.json")
    if done is not None and done.get("config_hash") == job["config_hash"]:
        return done
    cfg_file = d / "run_config.yaml"
    _write_config(job["config"], cfg_file)
    threads = max(1, int(job["resources"]["num_cpus"]))
    env = _child_env(job, threads)
    attempt = len(list(d.glob("pretrain_attempt_*.log"))) + 1
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "pas.pretrain", "--config", str(cfg_file), "--out", job["out"]]
    if job["config"]["train"]["torch_threads"] == 0:
        cmd += ["--set", f"train.torch_threads={threads}"]
    _call(cmd, d / f"pretrain_attempt_{attempt}.log", env)
    result = {"checkpoint": job["checkpoint"], "config_hash": job["config_hash"],
              "wall_time_s": time.perf_counter() - t0, "attempts": attempt, "finished": _now(),
              "metrics": _read_json(Path(job["out"]) / "metrics.json")}
    atomic_write_bytes(d / "result.json", (json.dumps(result, indent=2) + "\n").encode())
    return result


# ---- the driver ---------------------------------------------------------------------------------


def submission_order(specs: list[dict]) -> list[dict]:
    """Seed-major order: every row's first seed, then every row's second, and so on (rows keep
    the file's order). A sweep stopped early then has each method at least once rather than
    some methods with all their seeds and others with none."""
    rank = {seed: i for i, seed in enumerate(dict.fromkeys(s["seed"] for s in specs))}
    return sorted(specs, key=lambda s: rank[s["seed"]])


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m pas.sweep", description=__doc__.split("\n")[0])
    p.add_argument("--config", required=True, help="sweep file (configs/sweeps/*.yaml)")
    p.add_argument("--out", help="sweep folder (one sub-folder per row and seed); required "
                   "except with --bench-training")
    p.add_argument("--address", help="join this Ray cluster (HEAD:6379, or 'auto'); default: "
                   "start a local Ray on 127.0.0.1")
    p.add_argument("--max-retries", type=int, help="retries of a failed run (default: the "
                   "file's max_retries, else 2)")
    p.add_argument("--num-cpus", type=float, help="CPUs of the local Ray (default: all)")
    p.add_argument("--num-gpus", type=float, help="GPUs of the local Ray (default: detected)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override the sweep file, e.g. budget.total_steps=20000, seeds=[0,1], "
                   "methods.obs-fe.overrides.ppo.learning_rate=1e-4 (repeatable)")
    p.add_argument("--gt-vae", metavar="CHECKPOINT", help="use this GT-VAE (gt_vae.pt) for the "
                   "VAE rows instead of the file's gt_vae section")
    p.add_argument("--rows", help="only these rows (comma-separated)")
    p.add_argument("--seeds", help="only these of the planned seeds (comma-separated, e.g. 2); "
                   "unlike --set seeds=..., the plan in OUT/sweep.json stays the whole file's")
    p.add_argument("--dry-run", action="store_true", help="print the plan and exit")
    p.add_argument("--no-report", action="store_true", help="do not write OUT/report.md")
    b = p.add_argument_group("training benchmark (pas.experiments.bench_rows; no --out)")
    b.add_argument("--bench-training", action="store_true", help="instead of the sweep: time a "
                   "short real training of every selected learned row (--rows), its first seed, "
                   "once per round in rotated order; prints frames/s per round, medians, ratios")
    b.add_argument("--bench-steps", type=int, default=8000, help="env steps of each timed "
                   "training, rounded up to >= 2 updates (default 8000)")
    b.add_argument("--rounds", type=int, default=3, help="timings of every row (default 3)")
    b.add_argument("--bench-baseline", metavar="ROW", help="the row the ratios are to "
                   "(default: seq-obs-fe if selected, else the first selected row)")
    b.add_argument("--bench-out", metavar="FILE.json", help="also write the results as JSON")
    args = p.parse_args(argv)
    if args.out is None and not args.bench_training:
        p.error("the following arguments are required: --out")
    return args


def _loopback(address: str | None) -> bool:
    """No address (a local Ray) or a cluster on this machine's loopback (127.0.0.1:PORT)."""
    if address is None:
        return True
    host = address.split("://")[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


def _init_ray(args) -> Any:
    loopback = _loopback(args.address)
    if loopback:
        # Ray otherwise swaps 127.0.0.1 for this machine's network address and binds every
        # interface; read when ray is imported, and the raylet and workers inherit it.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    import ray
    if loopback:
        from ray._private import ray_constants
        ray_constants.ENABLE_RAY_CLUSTER = False  # in case ray was imported before
    runtime_env = {"env_vars": {"PYTHONPATH": os.pathsep.join(
        [str(PYTHON_DIR)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                             if p])}}
    kw = dict(include_dashboard=False, runtime_env=runtime_env, log_to_driver=False,
              logging_level="warning", configure_logging=True)
    if args.address is None:
        # address="local": always a new instance, never one found via RAY_ADDRESS or `ray start`.
        # Runs pass only small dicts: a small object store instead of 30% of the memory.
        ray.init(address="local", num_cpus=args.num_cpus or os.cpu_count(),
                 num_gpus=args.num_gpus, _node_ip_address="127.0.0.1",
                 object_store_memory=200 * 1024 ** 2, **kw)
    else:
        ray.init(address=args.address, **({"_node_ip_address": "127.0.0.1"} if loopback else {}),
                 **kw)
    return ray


def _lock(out: Path):
    """An exclusive lock on OUT/.sweep.lock for the driver's lifetime (None: held elsewhere)."""
    import fcntl
    fh = open(out / ".sweep.lock", "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return None
    return fh


def _fmt_rate(v) -> str:
    return "–" if not isinstance(v, (int, float)) else f"{100 * v:.1f}%"


def _bench_training(args) -> int:
    """--bench-training (pas.experiments.bench_rows, imported here: it imports this module)."""
    from pas.experiments.bench_rows import run_from_args
    return run_from_args(args)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.bench_training:
        return _bench_training(args)
    out = Path(args.out)
    try:
        sweep = load_sweep(args.config, args.set)
        if args.gt_vae:
            sweep["gt_vae"] = {"checkpoint": args.gt_vae}
        max_retries = args.max_retries if args.max_retries is not None else sweep.get(
            "max_retries", 2)
        if max_retries < 0:
            raise SweepError("--max-retries: must be >= 0")
        rows = [r.strip() for r in args.rows.split(",")] if args.rows else None
        gt_job, planned = plan_runs(sweep, out, rows, os.environ.get(FAIL_ONCE_ENV, ""))
        specs = _only_seeds(planned, args.seeds) if args.seeds else planned
        all_specs = plan_runs(sweep, out)[1] if rows else planned  # the whole plan: sweep.json
        states = {s["key"]: run_state(s) for s in specs}
    except ConfigError as e:
        print(f"pas.sweep: {e}", file=sys.stderr)
        return 2
    todo = [s for s in specs if states[s["key"]] == "todo"]
    skipped = len(specs) - len(todo)
    print(f"pas.sweep: {sweep['name']}: {len(specs)} runs ({len(sweep['methods'])} rows), "
          f"{skipped} already done, {len(todo)} to run, up to {max_retries} retries each")
    if args.dry_run:
        for s in specs:
            print(f"  {s['key']:<28} {states[s['key']]:<5} steps {s['total_steps'] if s['learned'] else '-':>9} "
                  f"episodes {s['eval_episodes']} cpus {s['resources']['num_cpus']:g} "
                  f"gpus {s['resources']['num_gpus']:g}")
        return 0

    out.mkdir(parents=True, exist_ok=True)
    lock = _lock(out)
    if lock is None:
        print(f"pas.sweep: another sweep is running into {out} ({out / '.sweep.lock'})",
              file=sys.stderr)
        return 2
    plan = {"name": sweep["name"], "source": sweep["source"], "created": _now(),
            "budget": sweep["budget"], "seeds": sweep["seeds"],
            "rows": {name: {"method": r["method"],
                            "seeds": r.get("seeds", sweep["seeds"]),
                            "config": r.get("config", [])}
                     for name, r in sweep["methods"].items()},
            "runs": [{k: s[k] for k in ("key", "row", "method", "seed", "total_steps",
                                        "eval_episodes", "config_hash", "resources")}
                     for s in all_specs],
            "gt_vae": gt_job["checkpoint"] if gt_job else (sweep.get("gt_vae") or {}).get(
                "checkpoint")}
    atomic_write_bytes(out / "sweep.json", (json.dumps(plan, indent=2) + "\n").encode())

    failures: list[tuple[str, str]] = []
    t0, started, cluster = time.perf_counter(), _now(), {}
    if todo:
        ray = _init_ray(args)
        try:
            total = ray.cluster_resources()
            cluster = {"ray": ray.__version__, "cpus": total.get("CPU", 0),
                       "gpus": total.get("GPU", 0), "nodes": len(ray.nodes())}
            for s in todo + ([gt_job] if gt_job else []):
                r = s["resources"]
                if args.address is None and (r["num_cpus"] > total.get("CPU", 0) or
                                             r["num_gpus"] > total.get("GPU", 0)):
                    raise SweepError(f"a run asks for {r['num_cpus']:g} CPUs / "
                                     f"{r['num_gpus']:g} GPUs, the local Ray has "
                                     f"{total.get('CPU', 0):g} / {total.get('GPU', 0):g}")
            print(f"pas.sweep: Ray {ray.__version__}, {total.get('CPU', 0):g} CPUs, "
                  f"{total.get('GPU', 0):g} GPUs"
                  + (f" at {args.address}" if args.address else " (local, 127.0.0.1)"))
            opts = dict(max_retries=max_retries, retry_exceptions=True)
            gt_ref = None
            if gt_job and any(s["needs_gt_vae"] for s in todo):
                r = gt_job["resources"]
                gt_ref = ray.remote(pretrain_gt_vae).options(
                    num_cpus=r["num_cpus"], num_gpus=r["num_gpus"], name="pas-gt-vae",
                    **opts).remote(gt_job)
            task = ray.remote(run_one)
            refs = {}
            for s in submission_order(todo):
                r = s["resources"]
                ref = task.options(num_cpus=r["num_cpus"], num_gpus=r["num_gpus"],
                                   name=f"pas-{s['key']}", **opts).remote(
                    s, gt_ref if s["needs_gt_vae"] else None)
                refs[ref] = s
            pending, n_done = list(refs), 0
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                s = refs[ready[0]]
                n_done += 1
                try:
                    res = ray.get(ready[0])
                    print(f"pas.sweep: [{n_done}/{len(todo)}] {s['key']} done: success "
                          f"{_fmt_rate(res['success_rate'])}, collision "
                          f"{_fmt_rate(res['collision_rate'])}, {res['train_steps']} steps, "
                          f"{res['wall_time_s']:.0f} s, attempt {res['attempts']}", flush=True)
                except Exception as e:  # noqa: BLE001 - one failed run must not stop the rest
                    msg = str(e).strip().splitlines()
                    failures.append((s["key"], msg[-1] if msg else type(e).__name__))
                    print(f"pas.sweep: [{n_done}/{len(todo)}] {s['key']} FAILED after "
                          f"{max_retries} retries: {' | '.join(msg[-6:])}", flush=True)
        except SweepError as e:
            print(f"pas.sweep: {e}", file=sys.stderr)
            return 2
        finally:
            ray.shutdown()
    wall = time.perf_counter() - t0
    _append_jsonl(out / "invocations.jsonl", {
        "started": started, "wall_time_s": round(wall, 1), "ran": len(todo) - len(failures),
        "skipped": skipped, "failed": [k for k, _ in failures], "address": args.address,
        "max_retries": max_retries, "sets": args.set, "rows": rows, "seeds": args.seeds,
        **cluster})
    print(f"pas.sweep: {len(todo) - len(failures)} runs finished, {skipped} skipped, "
          f"{len(failures)} failed in {wall:.0f} s -> {out}")
    for key, why in failures:
        print(f"  failed: {key}: {why}")
    if not args.no_report:
        from pas.eval.report import write_report
        write_report(out)
        print(f"pas.sweep: report -> {out / 'report.md'}")
    return 1 if failures else 0
