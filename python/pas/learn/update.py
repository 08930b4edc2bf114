"""The learning half of recurrent PPO: advantages, then epochs of minibatch steps.

``compute_advantages`` turns a filled ``RolloutStorage`` into normalised GAE advantages, returns
and (VAE methods) the PaS targets of the frozen GT-VAE. ``PPOUpdate.run`` then makes
``update_epochs`` passes over minibatches of whole-env sequences (the GRU re-run from each env's
stored step-0 state, reset at episode starts) with the clipped policy and value losses, the PaS
matching loss, the KL term, the optional estimation loss and the optional imitation loss of a
teacher's actions (``ppo.imitation``); a step whose loss or gradient is not
finite is skipped (``NonFiniteGuard``); afterwards the encoder's BatchNorm statistics are
refreshed from the rollout under the new weights. The update reads the storage and the model
only: a collector may fill another storage meanwhile.
"""

from __future__ import annotations

import collections
import contextlib

import torch

from pas.config import PPOConfig
from pas.learn.ppo import (compute_gae, estimation_loss, imitation_loss, kl_loss,
                           normalize_advantages, pas_matching_loss, policy_loss, value_loss)
from pas.learn.ppo.storage import RolloutStorage, grid_to_float
from pas.util import PasError

__all__ = ["MAX_NONFINITE", "NonFiniteGuard", "NonFiniteAbort", "PPOUpdate",
           "compute_advantages", "make_optimizer"]

MAX_NONFINITE = 10  # optimiser steps in a row with a non-finite loss or gradient that abort a run
TARGET_CHUNK = 128  # frames per GT-VAE pass: ~30% faster than one batch of all on a CPU (cache)


class NonFiniteAbort(PasError):
    """Too many optimiser steps in a row had a non-finite loss or gradient."""


class NonFiniteGuard:
    """Counts skipped steps: in total, and in a row (which abort past `limit`)."""

    def __init__(self, limit: int | None = None, total: int = 0):
        self.limit = MAX_NONFINITE if limit is None else int(limit)
        self.total, self.in_a_row = int(total), 0

    def good(self) -> None:
        self.in_a_row = 0

    def bad(self) -> None:
        self.total += 1
        self.in_a_row += 1
        if self.in_a_row >= self.limit:
            raise NonFiniteAbort(f"{self.in_a_row} non-finite losses or gradients in a row")


def make_optimizer(model, ppo: PPOConfig) -> tuple[torch.optim.Optimizer, list[list]]:
    """Adam over every trained parameter, and the groups clipped apart: one global norm
    (upstream); when the encoder runs in only some epochs (``encoder_epochs > 0``) it is clipped
    apart from the rest, so its large auxiliary gradients do not scale the policy's down (the RL's
    own CNN of ``model.rl_features`` is a third group)."""
    trained = model.policy_parameters()
    # fused: one kernel for the whole Adam step instead of a loop over the parameters (measured
    # here: 0.5 ms against 2.4 ms per step, a quarter of a GRU-only minibatch step on a CPU)
    optimizer = torch.optim.Adam(trained, lr=ppo.learning_rate, eps=ppo.adam_eps, fused=True)
    if ppo.encoder_epochs == 0:
        return optimizer, [trained]
    encoders = [list(e.parameters()) for e in (model.encoder, model.rl_encoder) if e is not None]
    inside = {id(param) for group in encoders for param in group}
    return optimizer, [*encoders, [param for param in trained if id(param) not in inside]]


def _phase(timer, name: str):
    """`timer`'s context for phase `name` (``pas.learn.train.Timer``), or nothing."""
    return contextlib.nullcontext() if timer is None else timer(name)


@torch.no_grad()
def compute_advantages(model, storage: RolloutStorage, ppo: PPOConfig, timer=None,
                       targets: bool = True) -> None:
    """GAE advantages (normalised over the rollout) and returns into `storage`; for the VAE
    methods also the PaS targets: the frozen GT-VAE's mean latent of every stored G_t (not with
    `targets` false: the collector computed them while acting). `timer` (optional) gets the
    phases ``gae`` and ``pas_targets``."""
    with _phase(timer, "gae"):
        adv, ret = compute_gae(storage.rewards, storage.values, storage.dones,
                               storage.truncated, storage.final_values, storage.last_value,
                               ppo.gamma, ppo.gae_lambda)
        storage.advantages.copy_(normalize_advantages(adv))
        storage.returns.copy_(ret)
    if storage.gt_latent is not None and targets:
        with _phase(timer, "pas_targets"):
            T, N = storage.num_steps, storage.num_envs
            gts = storage.gt.reshape(T * N, *storage.gt.shape[2:])
            storage.gt_latent.copy_(torch.cat([model.gt_latent(grid_to_float(chunk))
                                               for chunk in gts.split(TARGET_CHUNK)])
                                    .view(T, N, -1))


class PPOUpdate:
    """The optimiser steps on one rollout. `generator` shuffles the minibatches; `timer`
    (optional) gets the phases ``forward_loss``, ``backward`` (with the gradient clipping),
    ``optimizer_step`` and ``norm_refresh``."""

    def __init__(self, model, optimizer, clip_groups: list[list], ppo: PPOConfig,
                 generator: torch.Generator, guard: NonFiniteGuard, timer=None):
        self.model, self.optimizer, self.clip_groups = model, optimizer, clip_groups
        self.ppo, self.generator, self.guard = ppo, generator, guard
        self.timer = timer
        self.vae = model.gt_vae is not None
        # ppo.imitation: this update's weight of the teacher's negative log-likelihood (the
        # training loop sets it per update)
        self.imitation_coef = 0.0

    def run(self, storage: RolloutStorage) -> dict:
        """Every epoch and minibatch, then the BatchNorm refresh. Returns the mean of each
        logged loss over the steps taken and ``grad_steps``."""
        ppo = self.ppo
        sums, counts = collections.defaultdict(float), collections.defaultdict(int)
        for epoch in range(ppo.update_epochs):
            # The encoder runs (and learns) in the first encoder_epochs epochs; later epochs
            # reuse the latents acted on -- every epoch when 0 (paper).
            run_encoder = ppo.encoder_epochs == 0 or epoch < ppo.encoder_epochs
            skip = () if run_encoder else ("grid", "gt")
            for batch in storage.minibatches(ppo.num_minibatches, self.generator, skip=skip,
                                             seq_len=ppo.seq_len):
                logged = self.step(batch, run_encoder)
                for name, value in logged.items():
                    sums[name] += float(value.detach())
                    counts[name] += 1
        with _phase(self.timer, "norm_refresh"):
            self.refresh_norm_stats(storage)
        stats = {name: total / counts[name] for name, total in sums.items()}
        stats["grad_steps"] = counts["policy_loss"]
        return stats

    def losses(self, batch: dict, run_encoder: bool) -> tuple[torch.Tensor, dict]:
        """The total loss of one minibatch and its logged parts."""
        ppo, model = self.ppo, self.model
        steps, envs = batch["state"].shape[:2]
        grids = grid_to_float(batch["grid"]) if run_encoder else None
        ev = model.evaluate(grids, batch["state"], batch["hidden0"], batch["episode_start"],
                            batch["actions"], batch["noise"],
                            latents=None if run_encoder else batch["latents"],
                            detach_latent=not ppo.rl_trains_encoder, prior=batch.get("prior"))
        pg_loss, pstats = policy_loss(ev["logprob"], batch["logprobs"], batch["advantages"],
                                      ppo.clip_coef)
        v_loss = value_loss(ev["value"], batch["values"], batch["returns"], ppo.clip_coef,
                            ppo.clip_vloss)
        entropy = ev["entropy"].mean()
        loss = pg_loss + ppo.vf_coef * v_loss - ppo.ent_coef * entropy
        logged = {"policy_loss": pg_loss, "value_loss": v_loss, "entropy": entropy,
                  "approx_kl": pstats["approx_kl"], "clipfrac": pstats["clipfrac"]}
        if batch.get("teacher") is not None and self.imitation_coef > 0:
            imitation = imitation_loss(ev["mean"].reshape(-1, 2), batch["teacher"].reshape(-1, 2),
                                       model.action_squash)
            loss = loss + self.imitation_coef * imitation
            logged["imitation_loss"] = imitation
        if self.vae and ev["z"] is not None:
            pas = pas_matching_loss(ev["z"], batch["gt_latent"].reshape(steps * envs, -1))
            kl = kl_loss(ev["mu"], ev["logvar"])
            loss = loss + ppo.pas_coef * pas + ppo.kl_coef * kl
            est = torch.zeros((), device=loss.device)
            if ppo.est_coef > 0:
                decoded = model.decode(ev["z"])  # frozen weights, gradient to z
                gt = batch["gt"].reshape(steps * envs, *batch["gt"].shape[2:])
                est = estimation_loss(decoded, grid_to_float(gt))
                loss = loss + ppo.est_coef * est
            logged.update(pas_loss=pas, kl=kl, est_loss=est)
        return loss, logged

    def step(self, batch: dict, run_encoder: bool) -> dict:
        """One optimiser step; a non-finite loss or gradient skips it (never touching the
        weights) and returns nothing to log."""
        with _phase(self.timer, "forward_loss"):
            loss, logged = self.losses(batch, run_encoder)
            self.optimizer.zero_grad(set_to_none=True)
            ok = bool(torch.isfinite(loss))
        if ok:
            with _phase(self.timer, "backward"):
                loss.backward()
                norms = [torch.nn.utils.clip_grad_norm_(group, self.ppo.max_grad_norm)
                         for group in self.clip_groups]
                ok = all(bool(torch.isfinite(norm)) for norm in norms)
        if not ok:
            self.optimizer.zero_grad(set_to_none=True)
            self.guard.bad()
            return {}
        self.guard.good()
        with _phase(self.timer, "optimizer_step"):
            self.optimizer.step()
        return logged

    @torch.no_grad()
    def refresh_norm_stats(self, storage: RolloutStorage) -> None:
        """The encoder's BatchNorm statistics for the next rollout, from every
        ``norm_refresh_stride``-th step of every env of this one under the new weights (the
        quick preset: a quarter of the frames, within 0.03 sd / 8% of the whole rollout's)."""
        sub = storage.grid[::self.ppo.norm_refresh_stride]
        self.model.refresh_norm_stats(grid_to_float(sub.reshape(-1, *storage.grid.shape[2:])))
