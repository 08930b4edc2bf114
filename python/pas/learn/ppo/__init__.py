"""Recurrent PPO pieces: GAE, the clipped losses, reward scaling and the rollout storage (SPEC section 4)."""

from pas.learn.ppo.gae import compute_gae
from pas.learn.ppo.loss import (kl_loss, pas_matching_loss, estimation_loss, policy_loss, value_loss,
                          normalize_advantages, teacher_loss, teacher_weight, annealed_lr)
from pas.learn.ppo.reward_scale import RewardScaler
from pas.learn.ppo.storage import RolloutStorage

__all__ = ["compute_gae", "policy_loss", "value_loss", "pas_matching_loss", "kl_loss",
           "estimation_loss", "normalize_advantages", "teacher_loss", "teacher_weight",
           "annealed_lr", "RewardScaler", "RolloutStorage"]
