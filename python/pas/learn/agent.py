"""The learned-policy contract other parts of pas use (evaluation, rendering, export, inference).

    agent = load_agent("runs/quick_pas_vae")            # or build_agent(cfg) for a random one
    hidden = agent.initial_state(env.num_envs)
    obs, _ = env.reset()
    start = np.ones(env.num_envs, bool)
    while ...:
        actions, hidden = agent.act(obs, hidden, start)   # deterministic: latent and action means
        obs, r, term, trunc, info = env.step(actions)
        start = term | trunc                              # SAME_STEP autoreset: obs is the new episode
    estimate = agent.decode(obs)                          # (N, 100, 100) PaS estimate, VAE methods

A run folder holds ``config.yaml`` (the resolved config) and ``best.pt`` / ``latest.pt``; the
frozen GT-VAE's weights are inside the policy weights (and ``gt_vae.pt`` beside them, referenced
relatively from the config).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from pas.config import Config, ConfigError, load_config
from pas.eval.episodes import run_episodes, success_summary
from pas.learn.models import (GTVAE, OnRobotPolicy, OnRobotPriorPolicy, RecurrentActorCritic,
                              build_model, input_channels)
from pas.learn.models.vae import GRID_SIZE
from pas.learn.ppo.storage import grid_to_float, to_device
from pas.resources import find_data
from pas.sim.orca_policy import OrcaPolicy, make_shield

__all__ = ["Agent", "configure_torch", "AgentPolicy", "validation_scores", "largest_divisor",
           "build_agent", "load_agent", "resolve_device", "load_gt_vae_weights", "resolve_path",
           "run_folder_of", "WEIGHT_FILES"]

WEIGHT_FILES = ("best.pt", "latest.pt")  # load_agent takes the first that exists


def configure_torch(threads: int = 0) -> None:
    """Denormal floats flushed to zero on the CPU, then `threads` torch threads (0: torch's
    default).

    The weights and activations of a trained network drift into the denormal range (below
    1.2e-38), where x86 arithmetic is several times slower: a GT-VAE after 16 epochs took
    45.7 ms per training step on one thread against 17.7 ms flushed (15.5 ms fresh), so its
    epochs got slower the longer it trained. The setting is per thread and new threads (torch's
    OpenMP workers, the actor thread) inherit it when they are created, so it is made before
    any of them start; values that small change no result that matters.
    """
    torch.set_flush_denormal(True)
    if threads:
        torch.set_num_threads(int(threads))


def resolve_device(name: str = "auto") -> torch.device:
    """"auto" -> CUDA when present, else CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("device 'cuda' requested but CUDA is not available")
    return torch.device(name)


def resolve_path(path: str, base_dir: str | Path | None) -> Path:
    """A relative path is looked up beside `base_dir` first (a run folder), then from the cwd,
    then among the shipped files (``find_data``: ``docs/results/pas_vae_turtlebot/gt_vae.pt``
    works from any folder)."""
    p = Path(path)
    if not p.is_absolute() and base_dir is not None and (Path(base_dir) / p).exists():
        return Path(base_dir) / p
    return find_data(p)


def load_gt_vae_weights(gt_vae: GTVAE, path: str | Path) -> dict:
    """Loads a ``pas.pretrain`` checkpoint into `gt_vae`, checking the architecture matches."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"GT-VAE checkpoint {path} not found (train one with "
                                f"python -m pas.pretrain)")
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    ch, lat = tuple(ckpt.get("channels", ())), ckpt.get("latent_dim")
    if ch != gt_vae.channels or lat != gt_vae.latent_dim:
        raise ConfigError(f"{path}: GT-VAE has channels {ch} and latent {lat}, the config wants "
                          f"model.channels {gt_vae.channels} and latent {gt_vae.latent_dim}")
    size = int(ckpt.get("grid_size", GRID_SIZE))  # checkpoints before the option: 100
    if size != gt_vae.grid_size:
        raise ConfigError(f"{path}: GT-VAE trained on {size} x {size} grids, the config wants "
                          f"env.grid.size {gt_vae.grid_size} (pre-train one on this grid)")
    gt_vae.load_state_dict(ckpt["model"])
    gt_vae.eval()
    return ckpt


class Agent:
    """A learned policy and what it needs to act on ``CrowdVectorEnv`` observations."""

    def __init__(self, config: Config, model: RecurrentActorCritic, device="cpu"):
        self.config = config
        self.device = torch.device(device)
        self.model = model.to(self.device)
        self.model.eval()
        self.input_key = "gt" if config.model.grid_input == "gt" else "grid"
        self.in_channels = input_channels(config)

    def _grid(self, obs: dict) -> torch.Tensor:
        g = np.asarray(obs[self.input_key])[:, -self.in_channels:]
        return grid_to_float(to_device(np.ascontiguousarray(g), self.device))

    def _state(self, obs: dict) -> torch.Tensor:
        return to_device(np.asarray(obs["state"], np.float32), self.device)

    def initial_state(self, num_envs: int) -> torch.Tensor:
        """Zero GRU state (num_envs, rnn_hidden)."""
        return torch.zeros(num_envs, self.model.rnn_hidden, device=self.device)

    @torch.no_grad()
    def act(self, obs: dict, hidden: torch.Tensor, episode_start: np.ndarray,
            deterministic: bool = True, prior: np.ndarray | None = None
            ) -> tuple[np.ndarray, torch.Tensor]:
        """Actions (N, 2) float32 desired velocities and the new hidden state.

        episode_start (N,) bool: the observation begins an episode, the hidden state is reset.
        deterministic: latent mean and action mean (evaluation); false samples both.
        prior (N, 2): obs-orca's actions in these states (``env.orca_actions(False, ...)``),
        required by a policy that corrects obs-orca (``model.prior``).
        """
        self.model.eval()
        start = to_device(np.asarray(episode_start, np.float32), self.device)
        state = self._state(obs)
        u = None
        if prior is not None:
            u = self.model.sample_of(to_device(np.asarray(prior, np.float32), self.device), state)
        out = self.model.step(self._grid(obs), state, hidden.to(self.device), start,
                              deterministic=deterministic, prior=u)
        return out["action"].cpu().numpy().astype(np.float32), out["hidden"]

    @torch.no_grad()
    def decode(self, obs: dict) -> np.ndarray | None:
        """The PaS estimate (N, S, S) in [0, 1]: latent mean through the frozen GT decoder.

        None for methods without a VAE encoder.
        """
        if not self.model.is_gaussian or self.model.gt_vae is None:
            return None
        self.model.eval()
        mu, _ = self.model.encoder(self._grid(obs))
        return self.model.decode(mu)[:, 0].cpu().numpy().astype(np.float32)

    def on_robot_module(self) -> torch.nn.Module:
        """The deterministic on-robot computation (see ``OnRobotPolicy``; a policy that corrects
        obs-orca: ``OnRobotPriorPolicy``, with obs-orca's action as a fourth input), scriptable."""
        self.model.eval()
        return (OnRobotPriorPolicy if self.model.prior else OnRobotPolicy)(self.model).eval()


class AgentPolicy:
    """An ``Agent`` as a policy of the episode runner (``pas.eval.episodes``): the recurrent
    state kept per env, deterministic actions (latent and action means)."""

    def __init__(self, agent: Agent):
        self.agent = agent
        self.hidden = None
        self.has_decoder = None  # known after the first decode
        prior = agent.config.model.prior
        self.prior = OrcaPolicy(prior, agent.config) if prior else None
        self.shield = make_shield(agent.config)

    def reset(self, num_envs: int) -> None:
        self.hidden = self.agent.initial_state(num_envs)

    def act(self, env, obs: dict, episode_start: np.ndarray) -> np.ndarray:
        prior = None if self.prior is None else self.prior.act(env, obs, episode_start)
        actions, self.hidden = self.agent.act(obs, self.hidden, episode_start, deterministic=True,
                                              prior=prior)
        actions = np.ascontiguousarray(np.asarray(actions, np.float32))
        return actions if self.shield is None else self.shield(env, actions)

    def decode(self, obs: dict) -> np.ndarray | None:
        if self.has_decoder is False:
            return None
        est = self.agent.decode(obs)
        self.has_decoder = est is not None
        return None if est is None else np.asarray(est, np.float32)


def validation_scores(agent: Agent, env, episodes: int, seed_base: int) -> dict:
    """Deterministic episodes on the seeds ``seed_base .. seed_base + episodes - 1`` (training's
    validation, ``pas.select``): success / collision / timeout rates and the mean return."""
    records, _ = run_episodes(env, AgentPolicy(agent), episodes, seed_base)
    return success_summary(records)


def largest_divisor(episodes: int, limit: int) -> int:
    """The largest divisor of `episodes` not above `limit`: the number of envs that plays each
    seed once with every env busy to the end."""
    return max(d for d in range(1, min(episodes, limit) + 1) if episodes % d == 0)


def build_agent(cfg: Config, device: str = "cpu", load_gt_vae: bool = True,
                base_dir: str | Path | None = None) -> Agent:
    """A randomly initialised agent for ``cfg.method``.

    For the VAE methods the frozen GT-VAE is loaded from ``cfg.ppo.gt_vae`` when that is set
    (relative paths beside `base_dir` first) and `load_gt_vae` is true; otherwise it stays random.
    """
    model = build_model(cfg)
    if load_gt_vae and model.gt_vae is not None and cfg.ppo.gt_vae:
        load_gt_vae_weights(model.gt_vae, resolve_path(cfg.ppo.gt_vae, base_dir))
    return Agent(cfg, model, resolve_device(device))


def weights_file(run_dir: str | Path) -> Path:
    """The weights of a run folder: ``best.pt``, else ``latest.pt``."""
    d = Path(run_dir)
    for name in WEIGHT_FILES:
        if (d / name).is_file():
            return d / name
    raise FileNotFoundError(f"{d}: no {' or '.join(WEIGHT_FILES)}")


def run_folder_of(weights: str | Path) -> Path:
    """The run folder a weights file belongs to: the nearest of its folder and the one above
    (``top/`` files) that holds a ``config.yaml``."""
    w = Path(weights)
    for d in (w.parent, w.parent.parent):
        if (d / "config.yaml").is_file():
            return d
    raise FileNotFoundError(f"{w}: no config.yaml beside it or one folder up (not a pas.train "
                            f"run's weights?)")


def load_agent(checkpoint: str | Path, device: str = "cpu") -> Agent:
    """The agent saved in `checkpoint`: a run folder (``config.yaml`` + ``best.pt``, else
    ``latest.pt``), or one weights file of a run (``latest.pt``, a ``top/`` file) with the run's
    ``config.yaml``. A relative path missing from the current folder is looked up among the
    shipped policies (pas.resources: ``docs/results/pas_vae`` works from any folder)."""
    path = find_data(checkpoint)
    if path.is_file():
        d, weights = run_folder_of(path), path
    else:
        d = path
        weights = weights_file(d)
    cfg = load_config([d / "config.yaml"])
    dev = resolve_device(device)
    ckpt = torch.load(weights, map_location=dev, weights_only=True)
    model = build_model(cfg)
    model.load_state_dict(ckpt["model"])
    return Agent(cfg, model, dev)
