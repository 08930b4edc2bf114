"""PPO's clipped losses and the PaS auxiliary losses, as pure functions of tensors."""

from __future__ import annotations

import torch

from pas.learn.models.vae import gaussian_kl

__all__ = ["normalize_advantages", "policy_loss", "value_loss", "pas_matching_loss", "kl_loss",
           "estimation_loss", "imitation_loss", "annealed_lr"]


def normalize_advantages(adv: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """(A - mean) / (std + eps) over the whole rollout (upstream / ikostrikov)."""
    return (adv - adv.mean()) / (adv.std() + eps)


def policy_loss(new_logprob: torch.Tensor, old_logprob: torch.Tensor, advantages: torch.Tensor,
                clip_coef: float) -> tuple[torch.Tensor, dict]:
    """Clipped surrogate: mean of max(-A r, -A clip(r, 1 - eps, 1 + eps)), r = exp(new - old).

    Returns (loss, stats) with stats ``approx_kl`` (the (r - 1) - log r estimator) and
    ``clipfrac`` (share of samples with |r - 1| > eps), both detached.
    """
    log_ratio = new_logprob - old_logprob
    ratio = log_ratio.exp()
    unclipped = -advantages * ratio
    clipped = -advantages * torch.clamp(ratio, 1.0 - clip_coef, 1.0 + clip_coef)
    loss = torch.max(unclipped, clipped).mean()
    with torch.no_grad():
        stats = {"approx_kl": ((ratio - 1) - log_ratio).mean(),
                 "clipfrac": ((ratio - 1.0).abs() > clip_coef).float().mean()}
    return loss, stats


def value_loss(new_values: torch.Tensor, old_values: torch.Tensor, returns: torch.Tensor,
               clip_coef: float, clip: bool = True) -> torch.Tensor:
    """0.5 * mean of max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2) (or unclipped)."""
    unclipped = (new_values - returns).pow(2)
    if not clip:
        return 0.5 * unclipped.mean()
    v_clipped = old_values + torch.clamp(new_values - old_values, -clip_coef, clip_coef)
    return 0.5 * torch.max(unclipped, (v_clipped - returns).pow(2)).mean()


def pas_matching_loss(z_obs: torch.Tensor, z_gt: torch.Tensor) -> torch.Tensor:
    """L_PaS = mean over batch and latent elements of (z^G - z^O)^2; z^G is a fixed target.

    Upstream divided this mean again by the batch of 180; ``cfg.ppo.pas_coef`` (default 1/180)
    carries that factor instead.
    """
    return (z_obs - z_gt.detach()).pow(2).mean()


def kl_loss(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """Batch mean of KL(q(z | O) || N(0, I)) of the PaS encoder."""
    return gaussian_kl(mu, logvar)


def estimation_loss(decoded: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """||G_t - decode(z^O)||^2 summed over cells, mean over the batch (upstream's VAE term).

    `decoded` must come from the frozen decoder *with* autograd on, so the gradient reaches the
    PaS encoder (upstream computed it under no_grad, so it had none).
    """
    return (decoded - gt).pow(2).sum() / gt.shape[0]


def imitation_loss(mean: torch.Tensor, teacher_u: torch.Tensor, squash=None) -> torch.Tensor:
    """Mean over the batch of the squared distance between the action of the policy's mean and
    the teacher's action, both as fractions of each range (``LimitSquash.unit``; without a squash,
    in the env's units): mean and teacher_u (N, 2) are samples u of the distribution, teacher_u
    the one that gives the teacher's action (``LimitSquash.preimage``). A distance between the
    executed actions, not the teacher's log-likelihood: a teacher at its limits (obs-orca brakes
    and turns as hard as it can) has a preimage far out in u, and fitting its likelihood inflates
    the policy's std instead of moving its mean."""
    if squash is not None:
        mean, teacher_u = squash.unit(mean), squash.unit(teacher_u)
    return (mean - teacher_u).pow(2).sum(-1).mean()


def annealed_lr(lr: float, update: int, num_updates: int, knee_frac: float = 1.0,
                knee_lr: float = 0.0) -> float:
    """Learning rate of update ``update`` (0-based) of ``num_updates`` under linear decay.

    Piecewise linear through (0, lr), (knee_frac * num_updates, knee_lr) and (num_updates, 0);
    knee_frac = 1 is the plain line from lr to 0.
    """
    t = update / num_updates
    if knee_frac >= 1.0:
        return float(lr) * (1.0 - t)
    if t < knee_frac:
        return float(lr) + (float(knee_lr) - float(lr)) * t / knee_frac
    return float(knee_lr) * max(0.0, 1.0 - t) / (1.0 - knee_frac)
