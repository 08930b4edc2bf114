"""Recurrent PPO pieces: GAE, the clipped losses, reward scaling and the rollout storage (SPEC section 4)."""

from pas.ppo.gae import compute_gae
from pas.ppo.loss import (kl_loss, pas_matching_loss, estimation_loss, policy_loss, value_loss,
                          normalize_advantages, teacher_loss, teacher_weight, annealed_lr)
from pas.ppo.reward_scale import RewardScaler
from pas.ppo.storage import RolloutStorage

__all__ = ["compute_gae", "policy_loss", "value_loss", "pas_matching_loss", "kl_loss",
           "estimation_loss", "normalize_advantages", "teacher_loss", "teacher_weight",
           "annealed_lr", "RewardScaler", "RolloutStorage"]
