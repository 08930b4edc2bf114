"""The Gymnasium layer and the batched core: API, determinism, buffers, bad input."""

import gymnasium
import numpy as np
import pytest

import pas.sim.envs  # noqa: F401  (registers the ids)
from pas import _core
from pas.config import EnvConfig
from pas.sim.envs import CrowdNavEnv, CrowdVectorEnv, core_params, grid_values, make_buffers


def rollout(env, steps, seed):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    frames = [obs["grid"].copy()]
    for _ in range(steps):
        obs, *_ = env.step(rng.uniform(-2, 2, (env.num_envs, 2)).astype(np.float32))
        frames.append(obs["grid"].copy())
    return np.stack(frames)


def test_same_seed_same_episode_deterministic_test():
    a = rollout(CrowdVectorEnv(3), 50, seed=2000)
    b = rollout(CrowdVectorEnv(3), 50, seed=2000)
    assert np.array_equal(a, b)
    c = rollout(CrowdVectorEnv(3), 50, seed=2001)
    assert not np.array_equal(a, c)


def test_single_env_api_and_registration():
    env = gymnasium.make("pas/CircleCrossing-v0")
    obs, info = env.reset(seed=1000)
    assert env.observation_space.contains(obs)
    assert info["seed"] == 1000
    total = 0
    for _ in range(300):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        total += 1
        if term or trunc:
            assert "episode" in info
            assert info["code"] in (_core.INFO_SUCCESS, _core.INFO_COLLISION, _core.INFO_TIMEOUT)
            break
    assert term or trunc
    obs2, info2 = env.reset()
    assert info2["seed"] != 1000
    tb = gymnasium.make("pas/CircleCrossingTurtlebot-v0")
    obs, _ = tb.reset(seed=3)
    assert obs["state"].shape == (7,)


def test_vector_env_autoreset_same_step():
    env = gymnasium.make_vec("pas/CircleCrossing-v0", num_envs=4)
    assert isinstance(env.unwrapped, CrowdVectorEnv)
    env.reset(seed=0)
    ends = 0
    for _ in range(400):
        obs, r, term, trunc, info = env.step(np.zeros((4, 2), np.float32))  # stand still
        if (term | trunc).any():
            done = term | trunc
            assert info["_final_obs"].tolist() == done.tolist()
            ends += done.sum()
            # The returned observation is the first of the next episode: robot at rest.
            assert np.all(obs["state"][done, 2:] == 0)
            assert np.all(info["episode"]["seed"][done] % 4 == np.flatnonzero(done))
    assert ends >= 4


def test_seed_schedule():
    env = CrowdVectorEnv(5, seed_base=1000)
    assert [env.env_state(i)["seed"] for i in range(5)] == [1000, 1001, 1002, 1003, 1004]
    # Episode 1000 is the same whichever env plays it.
    single = CrowdNavEnv()
    single.reset(seed=1003)
    assert single.state()["robot_position"] == env.env_state(3)["robot_position"]


def test_float16_grids_hold_the_values():
    cfg = EnvConfig(grid_dtype="float16")
    a = CrowdVectorEnv(2, cfg)
    b = CrowdVectorEnv(2)
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    assert oa["grid"].dtype == np.float16
    assert np.array_equal(grid_values(oa["grid"]), grid_values(ob["grid"]))
    assert set(np.unique(grid_values(ob["grid"]))) <= {0.0, 0.5, 1.0}


def test_stack_is_oldest_first_and_padded_at_reset():
    env = CrowdVectorEnv(1)
    obs, _ = env.reset(seed=5)
    g = obs["grid"][0]
    assert all(np.array_equal(g[0], g[k]) for k in range(4))
    frames = [g[-1].copy()]
    for _ in range(3):
        obs, *_ = env.step(np.array([[1.0, 1.0]], np.float32))
        frames.append(obs["grid"][0, -1].copy())
    assert np.array_equal(obs["grid"][0], np.stack(frames))


def test_humans_stay_finite_and_within_speed():
    env = CrowdVectorEnv(4)
    env.reset(seed=0)
    for _ in range(300):
        env.step(np.random.default_rng(1).uniform(-3, 3, (4, 2)).astype(np.float32))
        for i in range(4):
            s = env.env_state(i)
            assert np.all(np.isfinite(s["humans"]))
            assert np.all(np.linalg.norm(s["humans"][:, 2:4], axis=1) <= 1.5 + 1e-6)


def test_bad_actions_and_buffers_raise():
    env = CrowdVectorEnv(2)
    with pytest.raises(ValueError, match=r"actions.shape should be \(2, 2\)"):
        env.step(np.zeros((3, 2), np.float32))
    core = env.core
    with pytest.raises(TypeError, match="actions.dtype should be float32"):
        core.step(np.zeros((2, 2), np.float64))
    with pytest.raises(ValueError, match="C-contiguous"):
        core.step(np.zeros((2, 4), np.float32)[:, ::2])
    bufs = make_buffers(2, EnvConfig())
    bufs["reward"] = np.zeros(3, np.float32)
    with pytest.raises(ValueError, match=r"reward.shape should be \(2,\)"):
        core.set_buffers(bufs, "uint8")
    bufs = make_buffers(2, EnvConfig())
    bufs["state"] = np.zeros((2, 4), np.float64)
    with pytest.raises(TypeError, match="state.dtype should be float32"):
        core.set_buffers(bufs, "uint8")
    bufs = make_buffers(2, EnvConfig())
    bufs["obs"] = bufs["obs"].transpose(0, 1, 3, 2)
    with pytest.raises(ValueError, match="C-contiguous"):
        core.set_buffers(bufs, "uint8")
    with pytest.raises(ValueError, match="unknown buffer"):
        core.set_buffers(dict(make_buffers(2, EnvConfig()), extra=np.zeros(2)), "uint8")
    # Non-finite actions are treated as zero and never poison the state.
    env.step(np.array([[np.nan, 1], [np.inf, -np.inf]], np.float32))
    assert np.all(np.isfinite(env.buffers["state"]))


@pytest.mark.parametrize("key,value,match", [
    ("time_step", 0.0, "scenario.time_step"),
    ("time_step", float("nan"), "scenario.time_step"),
    ("orca_time_horizon", -1.0, "scenario.orca_time_horizon"),
    ("robot_radius", -0.3, "scenario.robot_radius"),
    ("robot_max_speed", float("inf"), "scenario.robot_max_speed"),
    ("kinematics", "tank", "scenario.kinematics"),
    ("not_a_key", 1, "unknown parameter scenario.not_a_key"),
])
def test_invalid_env_params_name_the_parameter(key, value, match):
    params = core_params(EnvConfig())
    params["scenario"][key] = value
    with pytest.raises(ValueError, match=match):
        _core.BatchEnv(1, params, 0)


def test_wrong_param_type_is_a_type_error():
    params = core_params(EnvConfig())
    params["scenario"]["num_humans"] = "six"
    with pytest.raises(TypeError, match="scenario.num_humans"):
        _core.BatchEnv(1, params, 0)


def test_memory_stays_flat_over_many_resets():
    import resource

    env = CrowdVectorEnv(1)
    for s in range(2000):
        env.core.reset_env(0, s)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for s in range(20000):
        env.core.reset_env(0, s)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert after - before < 16 * 1024  # kB


def test_orca_robot_beats_standing_still():
    env = CrowdVectorEnv(20, seed_base=1000, copy=False)
    env.reset(seed=1000)
    success = np.zeros(20, bool)
    finished = np.zeros(20, bool)
    for _ in range(200):
        _, _, term, trunc, info = env.step(env.orca_actions(True))
        new = (term | trunc) & ~finished
        success |= new & (info["code"] == _core.INFO_SUCCESS)
        finished |= new
        if finished.all():
            break
    assert finished.all()
    assert success.sum() >= 15


def test_next_step_autoreset_keeps_the_final_state():
    from gymnasium.vector import AutoresetMode

    same = CrowdVectorEnv(1, seed_base=1000)
    nxt = CrowdVectorEnv(1, seed_base=1000, autoreset_mode=AutoresetMode.NEXT_STEP)
    a = np.zeros((1, 2), np.float32)
    for _ in range(300):
        s_obs, _, s_te, s_tr, s_info = same.step(a)
        n_obs, n_r, n_te, n_tr, n_info = nxt.step(a)
        if s_te[0] or s_tr[0]:
            break
    assert n_te[0] == s_te[0] and n_tr[0] == s_tr[0]
    assert "final_obs" not in n_info
    assert np.array_equal(n_obs["grid"], s_info["final_obs"]["grid"])
    assert nxt.env_state(0)["seed"] == 1000 and nxt.env_state(0)["step"] == 200
    # The next step starts seed 1001 and ignores its action.
    n_obs, n_r, n_te, n_tr, _ = nxt.step(np.ones((1, 2), np.float32))
    assert nxt.env_state(0)["seed"] == 1001 and nxt.env_state(0)["step"] == 0
    assert n_r[0] == 0 and not n_te[0] and not n_tr[0]
    assert np.array_equal(n_obs["grid"], s_obs["grid"])
