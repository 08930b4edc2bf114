"""Grid encoders the policy reads through (SPEC section 4, upstream notes 4.2-4.3).

- ``PaSEncoder``: the GT-VAE encoder architecture on the T_O = 4 observation stack (first conv
  4 -> 32); Gaussian latent of 128. Upstream ``Sensor_VAE``: 470,464 parameters. It has no decoder
  of its own; the PaS estimate comes from the frozen GT-VAE decoder. Randomly initialised, trained
  by PPO + PaS matching + KL (+ the optional estimation loss).
- ``CNNFeatureExtractor``: the same five conv blocks, then Linear 288 -> 128, a deterministic
  feature (no KL, no PaS). Upstream ``Sensor_CNN`` (1 channel, 366,144 parameters) and
  ``Sensor_CNN_seq`` (4 channels, 367,680).

Both take float grids (N, C, S, S) with values in [0, 1], S = ``grid_size`` (100 in the paper;
see ``pas.learn.models.vae`` for the geometry rule). ``forward`` returns (mu, logvar);
the CNN returns (feature, None) so the policy treats both alike.
"""

from __future__ import annotations

from typing import Optional, Sequence

import torch
from torch import nn

from pas.learn.models.vae import (GRID_SIZE, GaussianEncoder, conv_blocks, flat_side,
                                  init_orthogonal)

__all__ = ["PaSEncoder", "CNNFeatureExtractor"]


class PaSEncoder(GaussianEncoder):
    """Observation stack (N, in_channels, S, S) -> (mu, logvar) of the PaS latent z^O."""

    is_gaussian = True

    def __init__(self, in_channels: int = 4, channels: Sequence[int] = (32, 64, 128, 64, 32),
                 latent_dim: int = 128, grid_size: int = GRID_SIZE):
        super().__init__(in_channels, channels, latent_dim, grid_size)


class CNNFeatureExtractor(nn.Module):
    """Grid(s) (N, in_channels, S, S) -> deterministic feature (N, feature_dim)."""

    is_gaussian = False

    def __init__(self, in_channels: int = 1, channels: Sequence[int] = (32, 64, 128, 64, 32),
                 feature_dim: int = 128, grid_size: int = GRID_SIZE):
        super().__init__()
        self.in_channels = int(in_channels)
        self.latent_dim = int(feature_dim)
        self.grid_size = int(grid_size)
        self.trunk = conv_blocks(in_channels, channels)
        flat = channels[-1] * flat_side(self.grid_size, len(channels)) ** 2
        self.fc = init_orthogonal(nn.Linear(flat, feature_dim))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, Optional[torch.Tensor]]:
        x = x.contiguous(memory_format=torch.channels_last)
        return self.fc(torch.flatten(self.trunk(x), 1)), None
