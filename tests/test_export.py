"""pas.export: TorchScript parity with the eager agent, metadata, sha256, refusal of bad files.

Kinds: parity test (random-init agent, recorded simulator observations, <= 1e-5), file-integrity
tests (sha256 mismatch, truncation, missing sidecar, lying metadata refused before or at the probe
forward pass), and one run of each real command line.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from pas.deploy import export as E  # noqa: E402
from pas.config import load_config, save_config  # noqa: E402

SMALL = ["model.channels=[8,16,16,16,8]", "model.latent_dim=16", "model.rnn_hidden=16",
         "model.rnn_input=16", "model.actor_hidden=16", "model.critic_hidden=[16,8]"]
ROOT = Path(__file__).resolve().parents[1]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p)
    return env


@pytest.fixture(scope="module")
def agent():
    from pas.learn.agent import build_agent

    torch.manual_seed(0)
    return build_agent(load_config([], SMALL))


@pytest.fixture(scope="module")
def exported(agent, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "policy.ts"
    meta = E.export_policy(agent, out, parity_steps=24)
    return out, meta


@torch.no_grad()
def eager_vs_scripted(agent, scripted, records) -> tuple[float, float, float]:
    """max |delta action|, max |delta hidden| over `records` (each side carries its own hidden
    state, reset at episode starts; a policy that corrects obs-orca gets each record's prior on
    both sides), and the spread of the eager actions (a policy whose action
    never changes would make the comparison empty)."""
    h_eager = agent.initial_state(1)
    h_ts = torch.zeros(1, int(agent.model.rnn_hidden))
    d_act = d_hid = 0.0
    actions = []
    with_prior = bool(agent.model.prior)
    for r in records:
        a_eager, h_eager = agent.act(r, h_eager, r["start"], deterministic=True,
                                     prior=r["prior"] if with_prior else None)
        if r["start"][0]:
            h_ts = torch.zeros_like(h_ts)
        grid = torch.from_numpy(np.ascontiguousarray(r[agent.input_key]))
        inputs = (grid, torch.from_numpy(r["state"]), h_ts)
        if with_prior:
            inputs += (torch.from_numpy(r["prior"]),)
        a_ts, h_ts = scripted(*inputs)
        d_act = max(d_act, float(np.max(np.abs(a_eager - a_ts.numpy()))))
        d_hid = max(d_hid, float((h_eager.cpu() - h_ts).abs().max()))
        actions.append(a_eager)
    return d_act, d_hid, float(np.ptp(np.concatenate(actions), axis=0).min())


def test_parity_with_eager_agent(agent, exported):
    out, meta = exported
    assert meta["parity"]["max_abs_diff"] <= E.PARITY_TOL
    # And independently of the export's own check: load the file and compare again, the
    # recurrent state as well as the action.
    sha, m2 = E.verify_model_file(out)
    assert sha == meta["sha256"] and m2["config_hash"] == meta["config_hash"]
    scripted = torch.jit.load(str(out))
    records = E.record_observations(agent.config, agent, steps=30, seed=1003)
    d_act, d_hid, spread = eager_vs_scripted(agent, scripted, records)
    assert d_act <= E.PARITY_TOL and d_hid <= E.PARITY_TOL
    assert spread > 1e-3  # the actions vary: the comparison is not between constants


class _Drift(torch.nn.Module):
    """The scripted module with its hidden output off by 1e-3: what parity must catch."""

    def __init__(self, inner):
        super().__init__()
        self.inner = inner

    def forward(self, grid, state, hidden):
        a, h = self.inner(grid, state, hidden)
        return a, h + 1e-3


def test_parity_catches_a_diverging_hidden_state(agent, exported):
    records = E.record_observations(agent.config, agent, steps=8, seed=1003)
    _, d_hid, _ = eager_vs_scripted(agent, _Drift(torch.jit.load(str(exported[0]))), records)
    assert d_hid > E.PARITY_TOL


def test_metadata_contents(exported):
    _, meta = exported
    assert meta["grid"]["frames"] == 4 and meta["grid"]["rows"] == 100
    assert meta["kinematics"] == "holonomic" and meta["state"]["dim"] == 4
    assert meta["hidden"]["dim"] == 16 and meta["limits"]["time_step"] == 0.25
    assert len(meta["config_hash"]) == 64


def test_sha256_sidecar_format(exported):
    out, meta = exported
    line = out.with_name(out.name + ".sha256").read_text()
    assert line == f"{meta['sha256']}  {out.name}\n"


def _copy(exported, tmp_path):
    out, _ = exported
    dst = tmp_path / "p.ts"
    dst.write_bytes(out.read_bytes())
    (tmp_path / "p.ts.sha256").write_text(out.with_name(out.name + ".sha256").read_text())
    return dst


def test_modified_file_refused(exported, tmp_path):
    p = _copy(exported, tmp_path)
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0xFF
    p.write_bytes(bytes(data))
    with pytest.raises(E.ModelFileError, match="does not match"):
        E.verify_model_file(p)


def test_truncated_file_refused(exported, tmp_path):
    p = _copy(exported, tmp_path)
    p.write_bytes(p.read_bytes()[:1000])
    with pytest.raises(E.ModelFileError, match="does not match"):
        E.verify_model_file(p)


def test_missing_sidecar_refused(exported, tmp_path):
    p = _copy(exported, tmp_path)
    (tmp_path / "p.ts.sha256").unlink()
    with pytest.raises(E.ModelFileError, match="missing"):
        E.verify_model_file(p)


def test_truncated_file_with_matching_sha_refused(exported, tmp_path):
    """Even a consistent sidecar cannot make a truncated archive load."""
    import hashlib

    p = _copy(exported, tmp_path)
    data = p.read_bytes()[:5000]
    p.write_bytes(data)
    (tmp_path / "p.ts.sha256").write_text(hashlib.sha256(data).hexdigest() + "  p.ts\n")
    with pytest.raises(E.ModelFileError, match="not a readable"):
        E.verify_model_file(p)


def test_lying_metadata_refused_by_probe(exported, tmp_path):
    """Metadata that does not fit the module (grid 64x64 for a 100x100 encoder) fails the probe."""
    import hashlib
    import io

    from pas.deploy.infer import PolicyRunner

    out, meta = exported
    m = json.loads(json.dumps(meta))
    m["grid"]["rows"] = m["grid"]["cols"] = 64
    buf = io.BytesIO()
    torch.jit.save(torch.jit.load(str(out)), buf, _extra_files={"metadata.json": json.dumps(m)})
    p = tmp_path / "lie.ts"
    p.write_bytes(buf.getvalue())
    (tmp_path / "lie.ts.sha256").write_text(hashlib.sha256(buf.getvalue()).hexdigest() + "  x\n")
    with pytest.raises(E.ModelFileError, match="probe"):
        PolicyRunner(p)


def test_ground_truth_methods_not_exportable():
    from pas.learn.agent import build_agent

    a = build_agent(load_config([], SMALL + ["method=gt-fe", "model.encoder=cnn",
                                             "model.grid_input=gt", "model.sequence=false"]),
                    load_gt_vae=False)
    with pytest.raises(ValueError, match="ground-truth"):
        E.export_policy(a, "/nonexistent/x.ts")


def test_command_lines(agent, tmp_path):
    """python -m pas.export on a run folder, then python -m pas.infer refusing a damaged copy."""
    run = tmp_path / "run"
    run.mkdir()
    save_config(agent.config, run / "config.yaml")
    torch.save({"model": agent.model.state_dict()}, run / "best.pt")
    out = tmp_path / "policy.ts"
    r = subprocess.run([sys.executable, "-m", "pas.export", "--checkpoint", str(run), "--out",
                        str(out), "--parity-steps", "8"], env=_env(), capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "parity" in r.stdout and out.is_file()
    data = bytearray(out.read_bytes())
    data[-10] ^= 1
    out.write_bytes(bytes(data))
    r = subprocess.run([sys.executable, "-m", "pas.infer", "--model", str(out), "--lcm-url",
                        "memq://"], env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "refusing the model" in r.stderr and "sha256" in r.stderr


def test_goal_seeker_export(tmp_path):
    out = tmp_path / "goal.ts"
    meta = E.export_goal_seeker(load_config([], ["env.scenario.kinematics=unicycle"]), out)
    assert meta["kinematics"] == "unicycle" and meta["parity"]["max_abs_diff"] <= E.PARITY_TOL
    E.verify_model_file(out)
    # The loaded file: actions towards the goal, hidden state passed through unchanged.
    scripted = torch.jit.load(str(out))
    state = torch.tensor([[3.0, 4.0, 0.0, 0.0, math.atan2(-4.0, -3.0), 0.0, 0.0]])
    hidden = torch.randn(1, 8)
    grid = torch.zeros(1, 4, 100, 100, dtype=torch.uint8)
    action, h = scripted(grid, state, hidden)
    assert torch.equal(h, hidden)
    # facing the goal at rest: full dv towards it (clipped later), no turn
    assert float(action[0, 0]) > 0 and abs(float(action[0, 1])) < 1e-6


def test_rl_features_model_exports_with_parity(tmp_path):
    # model.rl_features: the scripted policy reads the RL's CNN beside the latent, as the agent.
    from pas.learn.agent import build_agent

    torch.manual_seed(0)
    two = build_agent(load_config([], [*SMALL, "model.rl_features=true"]))
    assert two.model.rl_encoder is not None
    out = tmp_path / "policy.ts"
    meta = E.export_policy(two, out, parity_steps=12)
    assert meta["parity"]["max_abs_diff"] <= E.PARITY_TOL
    d_act, d_hid, spread = eager_vs_scripted(
        two, torch.jit.load(str(out)), E.record_observations(two.config, two, steps=12, seed=7))
    assert d_act <= E.PARITY_TOL and d_hid <= E.PARITY_TOL and spread > 1e-3


PRIOR_CASES = {
    "unicycle, squashed": ["env.scenario.kinematics=unicycle", "env.scenario.robot_max_speed=0.5",
                           "robot_orca.pref_speed=0.5", "model.action_dist=squashed"],
    "holonomic, command": ["model.action_dist=command"],
    "holonomic, gaussian": ["model.action_dist=gaussian"],
}


@pytest.mark.parametrize("case", list(PRIOR_CASES))
def test_a_policy_that_corrects_obs_orca_exports_with_parity(case, tmp_path):
    """model.prior: the scripted module takes obs-orca's action as a fourth input, applies the
    preimage and the squash as the eager agent does, and the parity check feeds both sides the
    simulator's obs-orca action; fed another prior, the comparison sees it."""
    from pas.learn.agent import build_agent

    torch.manual_seed(0)
    a = build_agent(load_config([], [*SMALL, "model.prior=obs-orca", *PRIOR_CASES[case]]))
    with torch.no_grad():  # a correction that is not zero, so that the sum is checked too
        a.model.action_mean.bias.copy_(torch.tensor([0.2, -0.1]))
    out = tmp_path / "policy.ts"
    meta = E.export_policy(a, out, parity_steps=16)
    assert meta["prior"] == "obs-orca" and meta["prior_input"]["dim"] == 2
    assert meta["parity"]["max_abs_diff"] <= E.PARITY_TOL
    assert E.verify_model_file(out)[1]["prior"] == "obs-orca"
    scripted = torch.jit.load(str(out))
    records = E.record_observations(a.config, a, steps=16, seed=7)
    assert np.ptp(np.concatenate([r["prior"] for r in records]), axis=0).min() > 1e-3
    d_act, d_hid, spread = eager_vs_scripted(a, scripted, records)
    assert d_act <= E.PARITY_TOL and d_hid <= E.PARITY_TOL and spread > 1e-3
    wrong = [dict(r, prior=np.zeros_like(r["prior"])) for r in records]
    with torch.no_grad():
        h = torch.zeros(1, int(a.model.rnn_hidden))
        x = [scripted(torch.from_numpy(r["grid"]), torch.from_numpy(r["state"]), h,
                      torch.from_numpy(r["prior"]))[0] for r in wrong[:4]]
    assert max(float(np.abs(a.act(r, a.initial_state(1), r["start"], prior=r["prior"])[0]
                            - xi.numpy()).max()) for r, xi in zip(records[:4], x)) > 1e-3


def test_a_policy_that_corrects_obs_orca_trained_with_walls_is_refused(tmp_path):
    from pas.learn.agent import build_agent

    cfg = load_config([ROOT / "configs" / "corridor.yaml"], [*SMALL, "model.prior=obs-orca"])
    with pytest.raises(ValueError, match="trained with walls.*knows none"):
        E.export_policy(build_agent(cfg), tmp_path / "policy.ts", parity_steps=4)
    assert not (tmp_path / "policy.ts").exists()
