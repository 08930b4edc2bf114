"""Rollout collection: the training envs, their episodes in flight, and the rollout storage fill.

``RolloutCollector`` owns the ``CrowdVectorEnv`` of training, the current observation, the GRU
state and episode-start flags of every env and the statistics of finished episodes. Its
``collect(model, storage)`` acts ``num_steps`` times with sampled latents and actions and fills
the storage: observations, actions, log-probabilities, values, rewards, done and truncation
flags, V(final observation) of every timeout (bootstrapped: a timeout is not terminal), and the
value of the observation after the last step. It reads the model and writes the storage only,
never the optimiser, so it can run beside an update of another storage.

Resume is exact: ``state_dict()`` holds, per env, the seed of its episode in flight and the
actions taken in it so far, with the hidden state, the episode-start flags and the finished
episodes' statistics. ``load_state_dict`` resets each env to that seed and replays the actions
(the core is deterministic), so the envs stand where they stood when the checkpoint was taken.
"""

from __future__ import annotations

import collections
import contextlib

import numpy as np
import torch

from pas.config import Config
from pas.learn.ppo.storage import RolloutStorage, grid_to_float, to_device
from pas.learn.models import input_channels
from pas.sim.envs import CrowdVectorEnv
from pas.sim.orca_policy import OrcaPolicy, make_shield

__all__ = ["RolloutCollector", "RECENT_EPISODES"]

RECENT_EPISODES = 100  # finished episodes the logged training rates and returns are over


class RolloutCollector:
    """The training envs and everything about their episodes that outlives one rollout."""

    def __init__(self, cfg: Config, device: torch.device, timer=None):
        ppo = cfg.ppo
        self.num_envs, self.num_steps = ppo.num_envs, ppo.num_steps
        self.device = device
        self.input_key = "gt" if cfg.model.grid_input == "gt" else "grid"
        self.in_channels = input_channels(cfg)
        self.gaussian = cfg.model.encoder == "vae"
        self.seed_base = cfg.train.train_seed_base
        self.timer = timer
        # ppo.imitation: the teacher robot whose action in each state is stored beside the
        # policy's (the gt-orca / obs-orca baseline)
        self.teacher = OrcaPolicy(cfg.ppo.imitation, cfg) if cfg.ppo.imitation else None
        # model.prior: the robot whose action the policy's mean corrects, stored per step
        self.prior = OrcaPolicy(cfg.model.prior, cfg) if cfg.model.prior else None
        # model.shield: what the robot is sent, from the policy's action (the env's dynamics)
        self.shield = make_shield(cfg)
        # the frozen GT-VAE's PaS target of every G_t computed as it is stored (the actor thread
        # of async collection) instead of in compute_advantages
        self.targets_while_acting = False
        self.envs = CrowdVectorEnv(self.num_envs, cfg.env, seed_base=self.seed_base, copy=False)
        self.obs, _ = self.envs.reset(seed=self.seed_base)
        self.hidden = torch.zeros(self.num_envs, cfg.model.rnn_hidden, device=device)
        self.episode_start = torch.ones(self.num_envs, device=device)
        self.recent = collections.deque(maxlen=RECENT_EPISODES)  # (code, return, length)
        # the episodes in flight: their seeds and the actions taken in them so far
        self.episode_seed = self.seed_base + np.arange(self.num_envs, dtype=np.int64)
        self.episode_len = np.zeros(self.num_envs, np.int64)
        self.episode_actions = np.zeros((cfg.env.scenario.max_steps, self.num_envs, 2),
                                        np.float32)

    def _phase(self, name: str):
        return self.timer(name) if self.timer is not None else contextlib.nullcontext()

    def grids(self, obs: dict | None = None) -> torch.Tensor:
        """The encoder input of `obs` (default: the current observation) as uint8 codes."""
        obs = self.obs if obs is None else obs
        return to_device(obs[self.input_key][:, -self.in_channels:], self.device)

    @torch.no_grad()
    def collect(self, model, storage: RolloutStorage) -> dict:
        """Acts ``num_steps`` times with `model` (sampling) and fills `storage`, including
        ``storage.last_value``. Returns the summed reward of the rollout."""
        model.eval()
        reward_sum = 0.0
        for step in range(self.num_steps):
            with self._phase("inference"):
                actions = self._act(model, storage, step)
            with self._phase("simulation"):
                obs, reward, term, trunc, info = self.envs.step(actions)
            with self._phase("inference"):
                reward_sum += float(np.sum(reward))
                self._record(model, storage, step, obs, reward, term, trunc, info, actions)
        with self._phase("inference"):
            storage.last_value.copy_(model.value(
                grid_to_float(self.grids()), to_device(self.obs["state"], self.device),
                self.hidden, self.episode_start, noise=self._zero_noise(model, self.num_envs)))
        return {"reward_sum": reward_sum}

    def _zero_noise(self, model, rows: int):
        """The latent mean (zero noise) for the VAE methods, None for the others."""
        if not self.gaussian:
            return None
        return torch.zeros(rows, model.latent_dim, device=self.device)

    def _act(self, model, storage: RolloutStorage, step: int) -> np.ndarray:
        grid_codes = self.grids()
        storage.grid[step].copy_(grid_codes)
        state = to_device(self.obs["state"], self.device)
        storage.state[step].copy_(state)
        if self.gaussian:
            storage.gt[step].copy_(to_device(self.obs["gt"][:, -1:], self.device))
            if self.targets_while_acting:
                storage.gt_latent[step].copy_(model.gt_latent(grid_to_float(storage.gt[step])))
        storage.hidden[step].copy_(self.hidden)
        storage.episode_start[step].copy_(self.episode_start)
        prior = None
        if self.prior is not None:
            prior = self._orca_u(self.prior, model, state)
            storage.prior[step].copy_(prior)
        acted = model.step(grid_to_float(grid_codes), state, self.hidden, self.episode_start,
                           prior=prior)
        self.hidden = acted["hidden"]
        storage.actions[step].copy_(acted["raw_action"])  # what the PPO pass evaluates
        storage.logprobs[step].copy_(acted["logprob"])
        storage.values[step].copy_(acted["value"])
        storage.latents[step].copy_(acted["x"])
        if self.gaussian:
            storage.noise[step].copy_(acted["noise"])
        if storage.teacher is not None:
            if self.teacher is None:
                raise ValueError("the storage keeps a teacher's actions but ppo.imitation is ''")
            storage.teacher[step].copy_(self._orca_u(self.teacher, model, state))
        actions = acted["action"].cpu().numpy()
        return actions if self.shield is None else self.shield(self.envs, actions)

    def _orca_u(self, robot: OrcaPolicy, model, state: torch.Tensor) -> torch.Tensor:
        """`robot`'s action in the envs' current states, as the distribution's sample."""
        a = to_device(robot.act(self.envs, self.obs, None), self.device, torch.float32)
        return model.sample_of(a, state)

    def _record(self, model, storage: RolloutStorage, step: int, obs, reward, term, trunc, info,
                actions: np.ndarray) -> None:
        """The step's outcome into the storage and the episode bookkeeping."""
        self.obs = obs
        done = term | trunc
        storage.rewards[step].copy_(to_device(reward, self.device, torch.float32))
        storage.dones[step].copy_(to_device(done, self.device))
        storage.truncated[step].copy_(to_device(trunc, self.device))
        if trunc.any():
            # A timeout is not terminal: bootstrap from V(final observation), evaluated with the
            # hidden state that observation would have met (latent mean).
            idx = np.flatnonzero(trunc)
            final = info["final_obs"]
            fg = grid_to_float(to_device(final[self.input_key][idx, -self.in_channels:],
                                          self.device))
            fs = to_device(final["state"][idx], self.device)
            value = model.value(fg, fs, self.hidden[idx],
                                torch.zeros(len(idx), device=self.device),
                                noise=self._zero_noise(model, len(idx)))
            storage.final_values[step].zero_()
            storage.final_values[step, torch.as_tensor(idx, device=self.device)] = value
        self.episode_start = to_device(done, self.device, torch.float32)
        envs = np.arange(self.num_envs)
        self.episode_actions[self.episode_len, envs] = actions
        self.episode_len += 1
        for env in np.flatnonzero(done):
            if int(info["episode"]["seed"][env]) != self.episode_seed[env]:
                raise RuntimeError(f"training env {env} played seed "
                                   f"{info['episode']['seed'][env]}, expected "
                                   f"{self.episode_seed[env]}")
            self.recent.append((int(info["code"][env]), float(info["episode"]["r"][env]),
                                int(info["episode"]["l"][env])))
            self.episode_seed[env] += self.num_envs
            self.episode_len[env] = 0

    def episode_stats(self) -> dict:
        """Rates, mean return and length over the last ``RECENT_EPISODES`` finished episodes
        ('' before the first)."""
        from pas import _core
        if not self.recent:
            return dict.fromkeys(("success_rate", "collision_rate", "timeout_rate",
                                  "episode_return", "episode_length"), "")
        codes = np.array([code for code, _, _ in self.recent])
        return {"success_rate": float((codes == _core.INFO_SUCCESS).mean()),
                "collision_rate": float((codes == _core.INFO_COLLISION).mean()),
                "timeout_rate": float((codes == _core.INFO_TIMEOUT).mean()),
                "episode_return": float(np.mean([ret for _, ret, _ in self.recent])),
                "episode_length": float(np.mean([steps for _, _, steps in self.recent]))}

    # ---- exact resume ---------------------------------------------------------------------------

    def restart(self, seed_base: int) -> None:
        """Every env on a new episode, seeds from `seed_base` (a checkpoint without the
        episodes in flight)."""
        self.obs, _ = self.envs.reset(seed=seed_base)
        self.episode_seed = seed_base + np.arange(self.num_envs, dtype=np.int64)
        self.episode_len[:] = 0
        self.hidden.zero_()
        self.episode_start.fill_(1.0)

    def state_dict(self) -> dict:
        return {"episode_seed": torch.from_numpy(self.episode_seed.copy()),
                "episode_len": torch.from_numpy(self.episode_len.copy()),
                "episode_actions": torch.from_numpy(self.episode_actions.copy()),
                "hidden": self.hidden.cpu().clone(),
                "episode_start": self.episode_start.cpu().clone(),
                "recent": [list(episode) for episode in self.recent]}

    def load_state_dict(self, state: dict) -> None:
        """Puts every env back in its episode in flight: reset to its seed, actions replayed."""
        seeds = state["episode_seed"].numpy().astype(np.int64)
        lengths = state["episode_len"].numpy().astype(np.int64)
        actions = state["episode_actions"].numpy().astype(np.float32)
        if seeds.shape != (self.num_envs,) or actions.shape != self.episode_actions.shape:
            raise ValueError(f"the checkpoint's collector has {seeds.shape[0]} envs and "
                             f"{actions.shape[0]}-step episodes, this config "
                             f"{self.num_envs} and {self.episode_actions.shape[0]}")
        replay_steps(self.envs, seeds, lengths, actions)
        self.episode_seed, self.episode_len = seeds, lengths
        self.episode_actions = actions.copy()
        self.hidden = state["hidden"].to(self.device)
        self.episode_start = state["episode_start"].to(self.device)
        self.recent.clear()
        self.recent.extend((int(code), float(ret), int(steps))
                           for code, ret, steps in state["recent"])


def replay_steps(envs: CrowdVectorEnv, seeds: np.ndarray, lengths: np.ndarray,
                 actions: np.ndarray) -> None:
    """Leaves env i of `envs` after ``lengths[i]`` steps of the episode of seed ``seeds[i]``
    with actions ``actions[:lengths[i], i]``. The replays are aligned to end together: env i
    is reset to its seed at step ``K - lengths[i]`` of the K-step replay (before that it is
    stepped with zero actions, which its reset then forgets)."""
    total = int(lengths.max(initial=0))
    start = total - lengths
    batch = np.zeros((envs.num_envs, 2), np.float32)
    for step in range(total):
        for env in np.flatnonzero(start == step):
            envs.core.reset_env(int(env), int(seeds[env]))
        batch.fill(0.0)
        playing = np.flatnonzero(start <= step)
        batch[playing] = actions[step - start[playing], playing]
        envs.step(batch)
    for env in np.flatnonzero(lengths == 0):
        envs.core.reset_env(int(env), int(seeds[env]))
