"""The sha256 of a core env's whole output stream, the bit-identity check of
tests/test_open_stream.py and tests/test_wall_stream.py."""

from __future__ import annotations

import hashlib

import numpy as np

from pas.sim.envs import CrowdVectorEnv


def env_stream_digest(env_config, *, driver: str, seed_base: int, rng_seed: int, steps: int,
                      num_envs: int, keys=None) -> str:
    """`steps` steps of `num_envs` envs from seed `seed_base`, driven by uniform random actions
    (``driver`` "random", from ``rng_seed``) or the robot's ORCA ("gt" / "obs", its actions
    hashed too); after every step the buffers `keys` (default: every output buffer, the final
    frames of ended episodes included) are hashed."""
    env = CrowdVectorEnv(num_envs, env_config, seed_base=seed_base, copy=False)
    h = hashlib.sha256()
    rng = np.random.default_rng(rng_seed)
    try:
        env.reset(seed=seed_base)
        for _ in range(steps):
            if driver == "random":
                actions = rng.uniform(-2, 2, (num_envs, 2)).astype(np.float32)
            else:
                actions = env.orca_actions(driver == "gt", {})
                h.update(np.ascontiguousarray(actions).tobytes())
            env.step(actions)
            for key in keys if keys is not None else sorted(env.buffers):
                h.update(np.ascontiguousarray(env.buffers[key]).tobytes())
    finally:
        env.close()
    return h.hexdigest()
