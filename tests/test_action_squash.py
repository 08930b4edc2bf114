"""The squashed action distribution (``model.action_dist: squashed``, pas.learn.models.actions):
unit tests against independent computations (torch's transformed distributions, autograd
Jacobians), the env applying the action as sampled, and the export carrying the squash."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pas.config import load_config
from pas.learn.agent import build_agent
from pas.learn.models import LimitSquash, build_model, squash_for
from pas.learn.ppo.storage import grid_to_float

TINY = ["model.channels=[4,4,8,8,4]", "model.latent_dim=16", "model.rnn_hidden=16",
        "model.rnn_input=16", "model.actor_hidden=16", "model.critic_hidden=[16,16]",
        "model.state_embed=8"]
UNICYCLE = ["env.scenario.kinematics=unicycle", "env.scenario.robot_max_speed=0.5"]


def _cfg(*sets):
    return load_config([], [*TINY, "model.action_dist=squashed", *sets])


def _step_batch(model, n, kin_sets=(), seed=0):
    """n sampled steps of a fresh model on random grids and states."""
    grid, state, hidden, start = _inputs(n, kin_sets, seed)
    with torch.no_grad():
        return model.step(grid, state, hidden, start), state


def test_gaussian_is_the_default_and_has_no_squash():
    cfg = load_config([], TINY)
    assert cfg.model.action_dist == "gaussian" and squash_for(cfg) is None
    assert build_model(cfg).action_squash is None


def test_unicycle_samples_cover_the_limits_without_piling_up_at_them():
    torch.manual_seed(0)
    cfg = _cfg(*UNICYCLE)
    s = cfg.env.scenario
    out, _ = _step_batch(build_model(cfg), 4000, UNICYCLE)
    a = out["action"].numpy()
    for k, lim in enumerate((s.unicycle_max_dv, s.unicycle_max_dtheta)):
        x = a[:, k] / lim
        assert np.all(np.abs(x) < 1.0)                      # always executable as sampled
        assert np.mean(np.abs(x) > 0.99) < 0.02              # no pile-up at the bounds
        hist, _ = np.histogram(x, bins=10, range=(-1, 1))
        assert hist.min() > 0.02 * len(x), hist              # every tenth of the range used
    # Upstream's Gaussian with its initial std 1 on the same limits: clipped almost always.
    raw = torch.randn(4000).numpy()
    assert np.mean(np.abs(raw) > s.unicycle_max_dv) > 0.9


@pytest.mark.parametrize("dist", ["squashed", "command"])
def test_unicycle_logprob_is_the_density_of_the_applied_action(dist):
    """squashed: of the step a = lim tanh(u); command: of the command c = lim tanh(u)."""
    torch.manual_seed(1)
    cfg = load_config([], [*TINY, f"model.action_dist={dist}", *UNICYCLE])
    s = cfg.env.scenario
    model = build_model(cfg)
    grid, state, hidden, start = _inputs(64, UNICYCLE)
    with torch.no_grad():
        out = model.step(grid, state, hidden, start)
        ev = model.evaluate(grid[None], state[None], hidden, start[None], out["raw_action"][None],
                            noise=out["noise"][None])
    first = s.unicycle_max_dv if dist == "squashed" else s.robot_max_speed
    lim = torch.tensor([first, s.unicycle_max_dtheta])
    x = lim * torch.tanh(out["raw_action"])
    want = _tanh_density(model, ev["mean"][0], lim, x)
    assert torch.allclose(out["logprob"], want, atol=1e-3), (out["logprob"] - want).abs().max()
    assert torch.allclose(ev["logprob"][0], out["logprob"], atol=1e-5)
    if dist == "squashed":
        assert torch.allclose(out["action"], x)


def _tanh_density(model, mean, lim, x):
    """torch's own change of variables: log p(x), x = lim * tanh(u), u ~ N(mean, std)."""
    T = torch.distributions
    std = model.log_std.detach().exp().expand_as(mean)
    dist = T.TransformedDistribution(T.Normal(mean, std),
                                     [T.TanhTransform(), T.AffineTransform(0.0, lim)])
    return dist.log_prob(x).sum(-1)


def _inputs(n, kin_sets=(), seed=0):
    g = torch.Generator().manual_seed(seed)
    cfg = _cfg(*kin_sets)
    grid = torch.randint(0, 3, (n, 4, 100, 100), generator=g).to(torch.uint8)
    state = torch.randn(n, 7 if cfg.env.scenario.kinematics == "unicycle" else 4, generator=g)
    return grid_to_float(grid), state, torch.zeros(n, 16), torch.ones(n)


def test_holonomic_change_stays_inside_the_acceleration_disk():
    torch.manual_seed(2)
    cfg = _cfg()
    s = cfg.env.scenario
    out, state = _step_batch(build_model(cfg), 4000)
    dv = (out["action"] - state[:, 2:4]).norm(dim=-1).numpy()
    max_dv = s.robot_max_accel * s.time_step
    assert np.all(dv < max_dv) and np.quantile(dv, 0.9) > 0.5 * max_dv
    assert np.mean(dv > 0.99 * max_dv) < 0.1   # 2% of the disk's area; no pile-up at its rim
    # Upstream's Gaussian (std 1 on the target velocity): its change leaves the disk, and is
    # cut back to the rim by the env, almost always.
    raw = state[:, 2:4] + torch.randn(4000, 2)
    assert np.mean((raw - state[:, 2:4]).norm(dim=-1).numpy() > max_dv) > 0.9


@pytest.mark.parametrize("holonomic", [True, False])
def test_log_det_is_the_log_abs_jacobian(holonomic):
    sq = LimitSquash(holonomic, 0.25 if holonomic else 0.1, 0.0 if holonomic else 0.25)
    state = torch.tensor([[0.0, 0.0, 0.3, -0.2, 0.0, 0.0, 0.0]], dtype=torch.float64)
    for u in ([0.0, 0.0], [1e-8, -2e-8], [0.3, -1.2], [2.5, 0.1], [-4.0, 3.0]):
        u = torch.tensor([u], dtype=torch.float64)
        jac = torch.autograd.functional.jacobian(lambda x: sq(x, state)[0], u)[:, 0, :]
        want = torch.linalg.slogdet(jac)[1]
        assert sq.log_det(u)[0].item() == pytest.approx(want.item(), abs=1e-6), u


def test_log_det_is_finite_far_out():
    for holonomic in (True, False):
        sq = LimitSquash(holonomic, 0.25, 0.25)
        assert torch.isfinite(sq.log_det(torch.tensor([[40.0, -60.0]]))).all()


def test_evaluate_gives_the_logprob_of_the_step():
    torch.manual_seed(3)
    for sets in ((), UNICYCLE):
        model = build_model(_cfg(*sets))
        grid, state, hidden, start = _inputs(6, sets)
        with torch.no_grad():
            out = model.step(grid, state, hidden, start)
            ev = model.evaluate(grid.unsqueeze(0), state.unsqueeze(0), hidden, start.unsqueeze(0),
                                out["raw_action"].unsqueeze(0), noise=out["noise"].unsqueeze(0))
        assert torch.allclose(ev["logprob"][0], out["logprob"], atol=1e-5)


def test_the_env_applies_the_unicycle_action_as_sampled():
    from pas.sim.envs import CrowdVectorEnv

    cfg = _cfg(*UNICYCLE)
    s = cfg.env.scenario
    env = CrowdVectorEnv(2, cfg.env)
    obs, _ = env.reset(seed=5)
    a = np.array([[0.9 * s.unicycle_max_dv, -0.7 * s.unicycle_max_dtheta],
                  [-0.3 * s.unicycle_max_dv, 0.2 * s.unicycle_max_dtheta]], np.float32)
    v0 = obs["state"][:, 5].copy()
    obs, *_ = env.step(a)
    assert np.allclose(obs["state"][:, 5], np.clip(v0 + a[:, 0], -s.robot_max_speed,
                                                   s.robot_max_speed), atol=1e-6)
    assert np.allclose(obs["state"][:, 6], a[:, 1] / s.time_step, atol=1e-5)
    env.close()


def test_squashed_policy_exports_with_parity_and_acts_inside_the_limits(tmp_path):
    from pas.deploy import export as E
    from test_export import eager_vs_scripted

    torch.manual_seed(4)
    agent = build_agent(_cfg(*UNICYCLE, "env.grid.size=50", "env.grid.resolution=0.2",
                             "model.channels=[4,4,8,4]"))
    out = tmp_path / "policy.ts"
    meta = E.export_policy(agent, out, parity_steps=12)
    assert meta["parity"]["max_abs_diff"] <= E.PARITY_TOL
    assert meta["config"]["model"]["action_dist"] == "squashed"
    scripted = torch.jit.load(str(out))
    records = E.record_observations(agent.config, agent, steps=12, seed=7)
    d_act, d_hid, _ = eager_vs_scripted(agent, scripted, records)
    assert d_act <= E.PARITY_TOL and d_hid <= E.PARITY_TOL
    s = agent.config.env.scenario
    lim = torch.tensor([s.unicycle_max_dv, s.unicycle_max_dtheta])
    h = torch.zeros(1, int(agent.model.rnn_hidden))
    for r in records:
        grid = torch.from_numpy(np.ascontiguousarray(r[agent.input_key]))
        a, h = scripted(grid, torch.from_numpy(r["state"]), h)
        assert (a.abs() < lim).all()


# ---- model.action_dist: command (the velocity command, the step clipped to the base's limit) --

def _command(*sets):
    return load_config([], [*TINY, "model.action_dist=command", *sets])


def test_unicycle_command_covers_the_speed_range_and_the_step_follows_it():
    torch.manual_seed(5)
    cfg = _command(*UNICYCLE)
    s = cfg.env.scenario
    model = build_model(cfg)
    grid, state, hidden, start = _inputs(4000, UNICYCLE)
    state[:, 5] = torch.empty(4000).uniform_(-s.robot_max_speed, s.robot_max_speed)
    with torch.no_grad():
        out = model.step(grid, state, hidden, start)
    c = torch.tanh(out["raw_action"]) * torch.tensor([s.robot_max_speed, s.unicycle_max_dtheta])
    x = (c[:, 0] / s.robot_max_speed).numpy()
    hist, _ = np.histogram(x, bins=10, range=(-1, 1))
    assert hist.min() > 0.02 * len(x) and np.mean(np.abs(x) > 0.99) < 0.02, hist
    a = out["action"]
    want = torch.clamp(c[:, 0] - state[:, 5], -s.unicycle_max_dv, s.unicycle_max_dv)
    assert torch.allclose(a[:, 0], want, atol=1e-6)
    assert torch.allclose(a[:, 1], c[:, 1], atol=1e-6)
    assert (a[:, 0].abs() <= s.unicycle_max_dv + 1e-6).all()
    # near the commanded speed the step reaches it exactly: the target is held, not integrated
    near = (c[:, 0] - state[:, 5]).abs() < s.unicycle_max_dv
    assert near.sum() > 100
    assert torch.allclose(state[near, 5] + a[near, 0], c[near, 0], atol=1e-6)


def test_holonomic_command_is_clipped_to_the_acceleration_disk():
    torch.manual_seed(7)
    cfg = _command()
    s = cfg.env.scenario
    out, state = _step_batch(build_model(cfg), 4000)
    c_scale = LimitSquash(True, 1.0)(out["raw_action"], torch.zeros(4000, 4))  # tanh(r) u / r
    c = s.robot_max_speed * c_scale
    max_dv = s.robot_max_accel * s.time_step
    step = out["action"] - state[:, 2:4]
    assert (step.norm(dim=-1) <= max_dv + 1e-5).all()
    reach = (c - state[:, 2:4]).norm(dim=-1) <= max_dv
    far = ~reach
    assert reach.sum() > 10 and far.sum() > 10
    assert torch.allclose(out["action"][reach], c[reach], atol=1e-5)
    # beyond the disk the step points at the command, at the disk's rim
    cos = torch.nn.functional.cosine_similarity(step[far], (c - state[:, 2:4])[far], dim=-1)
    assert (cos > 1 - 1e-4).all()
    assert torch.allclose(step[far].norm(dim=-1), torch.full((int(far.sum()),), max_dv),
                          atol=1e-5)


@pytest.mark.parametrize("holonomic", [True, False])
def test_command_log_det_is_the_log_abs_jacobian_of_the_command(holonomic):
    sq = LimitSquash(holonomic, 0.25 if holonomic else 0.1, 0.0 if holonomic else 0.25,
                     max_speed=2.0 if holonomic else 0.5)
    ref = LimitSquash(holonomic, sq.max_speed, sq.max_dtheta)  # the same map onto c
    zero = torch.zeros(1, 7, dtype=torch.float64)
    for u in ([0.0, 0.0], [0.3, -1.2], [2.5, 0.1], [-4.0, 3.0]):
        u = torch.tensor([u], dtype=torch.float64)
        jac = torch.autograd.functional.jacobian(lambda x: ref(x, zero)[0], u)[:, 0, :]
        assert sq.log_det(u)[0].item() == pytest.approx(torch.linalg.slogdet(jac)[1].item(),
                                                        abs=1e-6), u


def test_command_policy_exports_with_parity(tmp_path):
    from pas.deploy import export as E

    torch.manual_seed(8)
    agent = build_agent(_command(*UNICYCLE, "env.grid.size=50", "env.grid.resolution=0.2",
                                 "model.channels=[4,4,8,4]"))
    meta = E.export_policy(agent, tmp_path / "policy.ts", parity_steps=12)
    assert meta["parity"]["max_abs_diff"] <= E.PARITY_TOL
    assert meta["config"]["model"]["action_dist"] == "command"


def test_an_unknown_action_dist_is_refused():
    from pas.util import PasError

    with pytest.raises((PasError, ValueError), match="action_dist"):
        load_config([], ["model.action_dist=velocity"])
