"""The committed results are recomputed, not trusted: the ORCA baselines on the first 50 test
seeds against docs/results/{gt,obs}_orca.json, and the shipped policy (docs/results/pas_vae)
exported with ``python -m pas.export`` and checked against the eager agent on real
observations.

Kinds: regression tests of committed numbers (exact per-episode outcomes: ORCA is deterministic)
and an export parity test. A change to the environment or ORCA that moves the baselines fails
here until docs/results is regenerated.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import pas

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
SUBSET = 50  # test seeds 1000..1049


def _run(*args, cwd, timeout=300):
    env = dict(os.environ, PYTHONPATH=str(Path(pas.__file__).resolve().parents[1]))
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize("method", ["gt-orca", "obs-orca"])
def test_orca_baseline_outcomes_match_the_committed_json(method, tmp_path):
    committed = json.loads((RESULTS / f"{method.replace('-', '_')}.json").read_text())
    base = committed["seed_base"]
    assert committed["method"] == method and committed["episodes"] == 500
    out = tmp_path / "res.json"
    r = _run("pas.evaluate", "--method", method, "--episodes", str(SUBSET), "--seed-base",
             str(base), "--num-envs", str(committed["num_envs"]), "--no-is", "--quiet",
             "--out", str(out), "--episodes-csv", str(tmp_path / "ep.csv"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    with open(tmp_path / "ep.csv") as fh:
        rows = {int(row["seed"]): row["outcome"] for row in csv.DictReader(fh)}
    seeds = range(base, base + SUBSET)
    assert sorted(rows) == list(seeds)
    for outcome, key in (("collision", "collision_seeds"), ("timeout", "timeout_seeds")):
        want = sorted(s for s in committed[key] if s in seeds)
        got = sorted(s for s, o in rows.items() if o == outcome)
        assert got == want, f"{method} {outcome} seeds on {base}..{base + SUBSET - 1}"
    # every other seed is a success, and the subset's own summary agrees with its rows
    res = json.loads(out.read_text())
    assert res["successes"] == sum(o == "success" for o in rows.values())
    assert res["collisions"] == len([s for s in committed["collision_seeds"] if s in seeds])


torch = pytest.importorskip("torch")


def test_shipped_policy_exports_with_parity_on_real_observations(tmp_path):
    from pas.deploy import export as E
    from pas.learn.agent import load_agent
    from test_export import eager_vs_scripted

    shipped = RESULTS / "pas_vae"
    out = tmp_path / "policy.ts"
    r = _run("pas.export", "--checkpoint", str(shipped), "--out", str(out), "--parity-steps",
             "20", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    sha, meta = E.verify_model_file(out)
    assert meta["parity"]["max_abs_diff"] <= E.PARITY_TOL and meta["parity"]["steps"] == 20
    # Independently of the export's own check: the loaded file against the eager agent on a
    # crowd episode the export did not record (seed 1003), actions and recurrent state.
    torch.set_num_threads(1)
    agent = load_agent(shipped)
    records = E.record_observations(agent.config, agent, steps=60, seed=1003)
    assert any(r["grid"].any() for r in records)  # humans in view: real observations
    d_act, d_hid, spread = eager_vs_scripted(agent, torch.jit.load(str(out)), records)
    assert d_act <= E.PARITY_TOL and d_hid <= E.PARITY_TOL, (d_act, d_hid)
    assert spread > 0.05  # a trained policy's actions vary along an episode


# What a re-export may change in the metadata: when and from which path it was made.
EXPORT_VARIES = ("created_utc", "source_checkpoint")


@pytest.mark.parametrize("name", ["pas_vae_turtlebot", "pas_vae_robust"])
def test_committed_policy_ts_is_what_its_checkpoint_exports(tmp_path, name):
    """docs/results/<name>/policy.ts against a fresh export of the same folder: the
    same weights and buffers and the same metadata, apart from EXPORT_VARIES; the configuration
    as resolved (a field added to the schema since, at its default, changes nothing). The file's
    sha256 differs between exports (the creation time is in the metadata, and TorchScript stores
    the installed torch's source paths and a random serialization id), so the test compares
    content."""
    from pas.config import config_from_dict, config_to_dict
    from pas.deploy import export as E

    shipped = RESULTS / name
    out = tmp_path / "policy.ts"
    r = _run("pas.export", "--checkpoint", str(shipped), "--out", str(out), "--parity-steps",
             "8", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    sha, meta = E.verify_model_file(shipped / "policy.ts")  # its sha256 file matches
    _, fresh = E.verify_model_file(out)
    keep = [k for k in sorted(set(meta) | set(fresh))
            if k not in EXPORT_VARIES + ("parity", "config")]
    assert config_to_dict(config_from_dict(meta["config"])) == \
        config_to_dict(config_from_dict(fresh["config"]))
    assert {k: meta.get(k) for k in keep} == {k: fresh.get(k) for k in keep}, (
        "the committed policy.ts was exported by other code: export it again with the command in "
        f"docs/results/{name}/README.md")
    a, b = torch.jit.load(str(shipped / "policy.ts")), torch.jit.load(str(out))
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
