"""RewardScaler: hand-computed steps, the running variance against numpy, state round trip."""

import numpy as np
import pytest

from pas.learn.ppo import RewardScaler


def test_two_hand_computed_steps():
    s = RewardScaler(2, gamma=0.5, eps=0.0)
    # returns [1, 3]: mean 2, variance 1
    assert s.scale(np.array([1.0, 3.0]), np.array([False, False])) == pytest.approx([1.0, 3.0])
    # returns [0.5 + 2, 1.5 + 0] = [2.5, 1.5]; all four seen: mean 2, variance 0.625
    out = s.scale(np.array([2.0, 0.0]), np.array([True, False]))
    assert s.var == pytest.approx(0.625) and s.mean == pytest.approx(2.0)
    assert out == pytest.approx([2.0 / np.sqrt(0.625), 0.0])
    # env 0 ended: its return restarts; env 1 carries on
    assert s.returns == pytest.approx([0.0, 1.5])
    s.scale(np.array([1.0, 1.0]), np.array([False, False]))
    assert s.returns == pytest.approx([1.0, 1.75])


def test_running_variance_equals_numpy_over_every_return_seen():
    rng = np.random.default_rng(3)
    s = RewardScaler(5, gamma=0.9)
    ret, seen = np.zeros(5), []
    for _ in range(200):
        r = rng.normal(size=5) * 3
        done = rng.random(5) < 0.1
        ret = ret * 0.9 + r
        seen.append(ret.copy())
        out = s.scale(r, done)
        assert out == pytest.approx(r / np.sqrt(np.var(seen) + 1e-8))
        ret[done] = 0.0
    assert s.mean == pytest.approx(np.mean(seen)) and s.var == pytest.approx(np.var(seen))


def test_state_round_trip_and_bad_input():
    a = RewardScaler(3, gamma=0.99)
    for k in range(4):
        a.scale(np.arange(3.0) + k, np.array([False, k == 2, False]))
    b = RewardScaler(3, gamma=0.99)
    b.load_state_dict(a.state_dict())
    r, d = np.array([0.5, -1.0, 2.0]), np.zeros(3, bool)
    assert a.scale(r, d) == pytest.approx(b.scale(r, d))
    with pytest.raises(ValueError, match="expected 3 rewards"):
        a.scale(np.zeros(4), np.zeros(4, bool))
    with pytest.raises(ValueError, match="saved state has 3 envs"):
        RewardScaler(2, gamma=0.99).load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="gamma"):
        RewardScaler(2, gamma=1.5)
