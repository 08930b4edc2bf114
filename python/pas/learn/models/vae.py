"""The GT-VAE of SPEC section 4 and the building blocks the other encoders share.

Sizes are upstream's (`Label_VAE`, `rl/pas_rnn_model.py:166-249`, upstream notes 4.1), with the
five channel counts configurable (``cfg.model.channels``; upstream 32, 64, 128, 64, 32):

    encoder  5 x [Conv 4x4 s2 p1, BatchNorm, ReLU]     100 -> 50 -> 25 -> 12 -> 6 -> 3
             Flatten (c5*3*3 = 288) -> Linear 256 (no activation)
             mu = Linear 256 -> 128, log sigma^2 = log(softplus(Linear 256 -> 128))
    decoder  Linear 128 -> c5*3*3, reshape (c5, 3, 3), ReLU, BN(c5)
             ConvT c5->c4 (3->6), ReLU, BN; ConvT c4->c3 (6->12), ReLU, BN;
             ConvT c3->c2 output_padding 1 (12->25), ReLU, BN; ConvT c2->c1 (25->50), ReLU, BN;
             ConvT c1->1 (50->100), Sigmoid

Parameters with the upstream channels: 835,201 (encoder with heads 468,928, decoder 366,273).
Initialisation as upstream: orthogonal weights (gain sqrt 2) and zero biases on every conv,
transposed conv and linear layer, except the mu / log-variance heads and BatchNorm (PyTorch
defaults).

Grids go in as float values in [0, 1] (G_t in {0, 1}, O_t in {0, 0.5, 1}), shape (N, C, S, S)
with S = ``grid_size`` (``cfg.env.grid.size``; 100 in the paper). Geometry rule: the encoder has
one block per entry of the channels and the flatten takes whatever side the blocks leave
(``conv_out_size``): 100 cells with 5 blocks and 50 cells (0.2 m over the same 10 m) with 4
blocks both end at 3 x 3, so the linear layers keep their sizes; the decoder mirrors the sizes.
"""

from __future__ import annotations

import math
from typing import Sequence

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["init_orthogonal", "conv_blocks", "GaussianEncoder", "Decoder", "GTVAE",
           "gaussian_kl", "elbo_loss", "conv_out_size", "flat_side", "GRID_SIZE"]

GRID_SIZE = 100  # the paper's cells per side (0.1 m over 10 m); cfg.env.grid.size overrides
_HIDDEN = 256  # the Linear after the flatten (upstream)


def init_orthogonal(module: nn.Module, gain: float = math.sqrt(2.0)) -> nn.Module:
    """Upstream ``init_``: orthogonal weights with `gain`, zero bias."""
    nn.init.orthogonal_(module.weight, gain=gain)
    if module.bias is not None:
        nn.init.zeros_(module.bias)
    return module


def conv_out_size(size: int = GRID_SIZE, blocks: int = 5) -> int:
    """Spatial size after `blocks` 4x4 stride-2 pad-1 convolutions (100 -> 3 for 5 blocks)."""
    for _ in range(blocks):
        size = (size + 2 - 4) // 2 + 1
    return size


def conv_blocks(in_channels: int, channels: Sequence[int]) -> nn.Sequential:
    """The shared encoder trunk: [Conv 4x4 s2 p1, BatchNorm, ReLU] per entry of `channels`.

    Weights are kept channels-last (NHWC) and the encoders convert their input likewise: the
    oneDNN convolutions, backward above all, run about 1.5-2x faster that way on CPU (measured on
    this machine, 180 stacks of 4x100x100); the numbers are the same.
    """
    layers: list[nn.Module] = []
    c_in = in_channels
    for c in channels:
        layers += [init_orthogonal(nn.Conv2d(c_in, c, 4, 2, 1)), nn.BatchNorm2d(c), nn.ReLU()]
        c_in = c
    return nn.Sequential(*layers).to(memory_format=torch.channels_last)


def flat_side(grid_size: int, blocks: int) -> int:
    """The side left by `blocks` conv blocks on a `grid_size` grid; refuses a grid the blocks
    shrink to nothing (fewer channels entries fit a smaller grid)."""
    side = conv_out_size(grid_size, blocks)
    if side < 1:
        raise ValueError(f"{blocks} conv blocks leave nothing of a {grid_size} x {grid_size} "
                         f"grid: give model.channels fewer entries (50 cells: 4 blocks)")
    return side


class GaussianEncoder(nn.Module):
    """Conv trunk + Linear 256 + Gaussian heads: the GT-VAE encoder (1 input channel) and the
    PaS encoder (4 input channels). ``forward`` returns (mu, logvar), each (N, latent_dim)."""

    def __init__(self, in_channels: int, channels: Sequence[int] = (32, 64, 128, 64, 32),
                 latent_dim: int = 128, grid_size: int = GRID_SIZE):
        super().__init__()
        self.in_channels = int(in_channels)
        self.channels = tuple(int(c) for c in channels)
        self.latent_dim = int(latent_dim)
        self.grid_size = int(grid_size)
        self.trunk = conv_blocks(in_channels, channels)
        flat = channels[-1] * flat_side(self.grid_size, len(channels)) ** 2
        self.fc = init_orthogonal(nn.Linear(flat, _HIDDEN))
        self.mu = nn.Linear(_HIDDEN, latent_dim)       # PyTorch default init (upstream)
        self.var = nn.Linear(_HIDDEN, latent_dim)      # PyTorch default init (upstream)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.fc(torch.flatten(self.trunk(x.contiguous(memory_format=torch.channels_last)), 1))
        # Upstream parameterises the variance with a softplus: log sigma^2 = log(softplus(.)).
        # The floor keeps the log finite where softplus underflows (inputs below about -100).
        logvar = torch.log(F.softplus(self.var(h)).clamp_min(1e-12))
        return self.mu(h), logvar


class Decoder(nn.Module):
    """Latent (N, latent_dim) -> grid estimate (N, 1, S, S) in (0, 1), S = `grid_size`."""

    def __init__(self, channels: Sequence[int] = (32, 64, 128, 64, 32), latent_dim: int = 128,
                 grid_size: int = GRID_SIZE):
        super().__init__()
        c = list(channels)
        self.c_last = c[-1]
        self.side = flat_side(grid_size, len(c))
        self.fc = init_orthogonal(nn.Linear(latent_dim, c[-1] * self.side ** 2))
        self.bn0 = nn.BatchNorm2d(c[-1])
        layers: list[nn.Module] = []
        rev = c[::-1]  # 32, 64, 128, 64, 32 -> ConvT 32->64, 64->128, 128->64, 64->32
        size = self.side
        for i in range(len(rev) - 1):
            # Stride-2 transposed convs double the size; add one where the encoder floored
            # (12 -> 25 for the 100-cell grid).
            target = _encoder_sizes(grid_size, len(c))[-(i + 2)]
            pad = target - 2 * size
            layers += [init_orthogonal(nn.ConvTranspose2d(rev[i], rev[i + 1], 4, 2, 1,
                                                          output_padding=pad)),
                       nn.ReLU(), nn.BatchNorm2d(rev[i + 1])]
            size = target
        target = grid_size
        layers += [init_orthogonal(nn.ConvTranspose2d(rev[-1], 1, 4, 2, 1,
                                                      output_padding=target - 2 * size)),
                   nn.Sigmoid()]
        self.net = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        h = self.fc(z).view(-1, self.c_last, self.side, self.side)
        return self.net(self.bn0(F.relu(h)))  # upstream order: ReLU then BatchNorm


def _encoder_sizes(size: int, blocks: int) -> list[int]:
    out = [size]
    for _ in range(blocks):
        size = (size + 2 - 4) // 2 + 1
        out.append(size)
    return out


class GTVAE(nn.Module):
    """The ground-truth VAE: G_t (N, 1, S, S) -> (reconstruction, mu, logvar), S = `grid_size`.

    ``forward`` samples z = mu + sigma * eps in training mode and uses z = mu in eval mode
    (upstream always sampled; ours: the mean whenever the model is evaluated or frozen).
    """

    def __init__(self, channels: Sequence[int] = (32, 64, 128, 64, 32), latent_dim: int = 128,
                 grid_size: int = GRID_SIZE):
        super().__init__()
        self.channels = tuple(int(c) for c in channels)
        self.latent_dim = int(latent_dim)
        self.grid_size = int(grid_size)
        self.encoder = GaussianEncoder(1, channels, latent_dim, grid_size)
        self.decoder = Decoder(channels, latent_dim, grid_size)

    def forward(self, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mu, logvar = self.encoder(g)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu) if self.training else mu
        return self.decoder(z), mu, logvar


def gaussian_kl(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """Batch mean of KL(N(mu, sigma^2) || N(0, I)) = -1/2 sum(1 + log sigma^2 - mu^2 - sigma^2)."""
    return (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(dim=1)).mean()


def elbo_loss(recon: torch.Tensor, target: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor,
              kl_coef: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Upstream's VAE loss: summed squared error / batch + kl_coef * KL.

    Returns (loss, reconstruction term, KL term).
    """
    rec = (recon - target).pow(2).sum() / target.shape[0]
    kl = gaussian_kl(mu, logvar)
    return rec + kl_coef * kl, rec, kl
