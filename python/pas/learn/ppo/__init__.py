"""Recurrent PPO pieces: GAE, the clipped losses and the rollout storage (SPEC section 4)."""

from pas.learn.ppo.gae import compute_gae
from pas.learn.ppo.loss import (annealed_lr, estimation_loss, imitation_loss, kl_loss,
                                normalize_advantages, pas_matching_loss, policy_loss, value_loss)
from pas.learn.ppo.storage import RolloutStorage

__all__ = ["compute_gae", "policy_loss", "value_loss", "pas_matching_loss", "kl_loss",
           "estimation_loss", "imitation_loss", "normalize_advantages", "annealed_lr", "RolloutStorage"]
