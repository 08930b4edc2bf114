"""Rollout storage for recurrent PPO: T steps x N envs, minibatches of sequences.

Every per-step tensor is (T, N, ...). The hidden state is stored for every step (the GRU state
*before* the step, before the episode-start reset); the update re-runs each sequence (an env's
whole T-step rollout, or with ``seq_len`` L one of its T / L stretches of L steps) from the state
stored before its first step and resets where ``episode_start`` is 1, so back-propagation
through time spans the sequence exactly as it was acted (ikostrikov's recurrent generator keeps
the same time order).
Grids are kept as the env's uint8 codes (value * 2) to keep the rollout small.
"""

from __future__ import annotations

from typing import Iterator, Optional

import torch

__all__ = ["RolloutStorage", "grid_to_float", "to_device"]


def to_device(array, device: torch.device, dtype: Optional[torch.dtype] = None) -> torch.Tensor:
    """A host array (the env's numpy buffers) as a tensor on `device`.

    On the CPU this is ``torch.as_tensor``: no copy where the dtype already matches. On CUDA the
    array is first copied into page-locked (pinned) host memory from torch's caching host
    allocator and then sent with ``non_blocking=True``: the copy is a DMA transfer queued on the
    current stream, and the allocator keeps the pinned block until that copy has completed, so
    the host buffer is never reused while it is in flight.
    """
    t = torch.as_tensor(array, dtype=dtype)
    if device.type != "cuda":
        return t.to(device)
    return t.pin_memory().to(device, non_blocking=True)


def grid_to_float(x: torch.Tensor) -> torch.Tensor:
    """uint8 codes (0 free, 1 unknown, 2 occupied) -> float values 0, 0.5, 1; floats unchanged."""
    if x.dtype == torch.uint8:
        return x.float().mul_(0.5)
    return x.float()


class RolloutStorage:
    """Preallocated rollout tensors on `device`.

    grid_shape: (C, H, W) of the encoder input; gt_shape: (1, H, W) when the estimation loss
    needs G_t, else None; latent_dim: size of the stored latent noise and PaS target;
    reads_dim: size of the stored policy inputs (the model's ``reads_dim``, 0: none);
    teacher: store a teacher's action per step (``ppo.imitation``); prior: the prior's
    (``model.prior``), both as the distribution's sample.
    """

    def __init__(self, num_steps: int, num_envs: int, grid_shape, state_dim: int,
                 rnn_hidden: int, latent_dim: int = 0, gaussian: bool = False, gt_shape=None,
                 reads_dim: int = 0, teacher: bool = False, prior: bool = False,
                 grid_dtype: torch.dtype = torch.uint8, device: str | torch.device = "cpu"):
        T, N = num_steps, num_envs
        z = dict(device=device)
        self.num_steps, self.num_envs = T, N
        self.grid = torch.zeros((T, N, *grid_shape), dtype=grid_dtype, **z)
        self.gt = None if gt_shape is None else torch.zeros((T, N, *gt_shape), dtype=grid_dtype, **z)
        self.state = torch.zeros((T, N, state_dim), **z)
        self.hidden = torch.zeros((T, N, rnn_hidden), **z)
        self.episode_start = torch.zeros((T, N), **z)
        self.actions = torch.zeros((T, N, 2), **z)
        self.logprobs = torch.zeros((T, N), **z)
        self.values = torch.zeros((T, N), **z)
        self.rewards = torch.zeros((T, N), **z)
        self.dones = torch.zeros((T, N), **z)
        self.truncated = torch.zeros((T, N), **z)
        self.final_values = torch.zeros((T, N), **z)
        # the policy's inputs acted on (z, or [c, z] with model.rl_features)
        self.latents = torch.zeros((T, N, reads_dim), **z) if reads_dim else None
        self.noise = torch.zeros((T, N, latent_dim), **z) if gaussian else None
        self.gt_latent = torch.zeros((T, N, latent_dim), **z) if gaussian else None
        # ppo.imitation: the teacher's action in each state, as the distribution's sample u
        self.teacher = torch.zeros((T, N, 2), **z) if teacher else None
        self.prior = torch.zeros((T, N, 2), **z) if prior else None
        self.advantages = torch.zeros((T, N), **z)
        self.returns = torch.zeros((T, N), **z)
        self.last_value = torch.zeros(N, **z)  # V of the observation after the last step

    def state_dict(self) -> dict:
        """Every tensor (CPU copies): a filled rollout not yet trained on, for latest.pt."""
        return {name: tensor.cpu().clone() for name, tensor in vars(self).items()
                if isinstance(tensor, torch.Tensor)}

    def load_state_dict(self, state: dict) -> None:
        for name, tensor in state.items():
            getattr(self, name).copy_(tensor)

    def minibatches(self, num_minibatches: int, generator: Optional[torch.Generator] = None,
                    skip: tuple = (), seq_len: int = 0) -> Iterator[dict]:
        """Shuffled sequences split into `num_minibatches` groups; each yields the (L, B, ...)
        steps of its B sequences plus ``hidden0`` (B, H), the GRU state stored before each
        sequence's first step. A sequence is `seq_len` consecutive steps of one env (0: the
        whole rollout, L = T, the sequences are the envs). Fields named in `skip` come back as
        None (saves copying grids that are not needed)."""
        T, N = self.num_steps, self.num_envs
        L = seq_len or T
        if T % L:
            raise ValueError(f"seq_len ({seq_len}) must divide num_steps ({T})")
        chunks = T // L
        if (N * chunks) % num_minibatches:
            raise ValueError(f"num_minibatches ({num_minibatches}) must divide the "
                             f"{N * chunks} sequences")
        perm = torch.randperm(N * chunks, generator=generator).to(self.grid.device)
        offsets = torch.arange(L, device=self.grid.device).unsqueeze(1)
        names = ("grid", "gt", "state", "episode_start", "actions", "logprobs", "values",
                 "advantages", "returns", "noise", "gt_latent", "latents", "teacher", "prior")
        for idx in perm.view(num_minibatches, -1):
            if chunks == 1:  # whole rollouts: every step of the envs idx
                rows, env, mb = slice(None), idx, {"hidden0": self.hidden[0, idx]}
            else:  # sequence i: env i % N from step (i // N) * L
                env, start = idx % N, (idx // N) * L
                mb = {"hidden0": self.hidden[start, env]}
                rows, env = start.unsqueeze(0) + offsets, env.unsqueeze(0)
            for name in names:
                t = getattr(self, name)
                mb[name] = None if t is None or name in skip else t[rows, env]
            yield mb
