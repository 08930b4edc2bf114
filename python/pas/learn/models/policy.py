"""The recurrent actor-critic of SPEC section 4 (upstream ``PASRNN`` + ``model.Policy``, notes 4.4).

    s^R (N, 4) --Linear 4->16 (no activation)--+
                                               +-> concat 144 -> Linear 64, ReLU -> GRU(64 -> 128)
    grid -> encoder -> z (N, 128) -------------+      -> Linear 128 -> 128 (no activation) = f
    actor   f -> Linear 128, Tanh, Linear 128, Tanh -> Linear 2 = action mean (gain 1)
    critic  f -> Linear 128, Tanh, Linear 32, Tanh -> Linear 1
    actions ~ N(mean, exp(log_std)^2), log_std a state-independent parameter (init 0), no squashing
    (``model.action_dist: squashed``: the sample u is mapped inside the robot's limits by
    ``action_squash``, with the exact log-probability of the applied action; models/actions.py)

With ``prior`` (``model.prior: obs-orca``, ours) the policy corrects a model-based robot: the
action mean is p + the actor's output, p the distribution's sample that gives obs-orca's action in
the same state (``LimitSquash.preimage``; the env's action itself without a squash), which the
caller computes and passes to ``step`` / ``evaluate``. The last actor layer starts at zero and
log_std at log 0.3 (``PRIOR_INIT_STD``), so the untrained mean policy is obs-orca and the first
rollouts explore near it. p is a function of the state, so the PPO ratio stays exact; the critic
does not read it. On the robot the driver computes obs-orca's action and sends it with every
observation; the exported module (``OnRobotPriorPolicy``) takes it as a fourth input.

With ``rl_encoder`` (``model.rl_features``) the policy reads [c, z] instead of z: c (N, 128) the
same grids through a CNN of its own that only the RL losses train, beside the VAE latent. The
policy's input x (``reads``) is what the rollout stores for the epochs that skip the encoders.

154,325 parameters outside the encoder with the upstream sizes. Orthogonal init (gain sqrt 2, zero
bias) everywhere as upstream, the action mean with gain 1; the GRU gets orthogonal weights and
zero biases.

For the VAE encoders z is the reparameterised sample mu + sigma * eps in training, so the RL loss
reaches the encoder; ``deterministic=True`` uses mu (evaluation, deployment). The noise eps drawn
while acting is stored and reused in the update, so that the PPO ratio compares the same function
of the same input (ours; upstream drew fresh noise in the update).

BatchNorm (ours; see docs/learning.md): the encoder always normalises with its running statistics
(eval mode) when acting and in the PPO passes, the same computation as at deployment where the
batch is one frame; ``refresh_norm_stats`` updates those statistics with a no-grad pass over each
rollout. The frozen GT-VAE is in eval mode always, whatever ``train()`` is called with, so its
statistics never drift.
"""

from __future__ import annotations

import math
from typing import Optional

import torch
from torch import nn
from torch.nn import functional as F

from pas.learn.models.actions import LimitSquash
from pas.learn.models.vae import GTVAE, init_orthogonal

__all__ = ["RecurrentActorCritic", "OnRobotPolicy", "OnRobotPriorPolicy", "ACTION_DIM",
           "PRIOR_INIT_STD"]

ACTION_DIM = 2
PRIOR_INIT_STD = 0.3  # with a prior: the exploration std (of u) at the start


def _mlp(sizes, act=nn.Tanh) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [init_orthogonal(nn.Linear(a, b)), act()]
    return nn.Sequential(*layers)


class RecurrentActorCritic(nn.Module):
    """Encoder + robot-state embedding + GRU + actor / critic heads (+ the frozen GT-VAE).

    encoder: a ``PaSEncoder`` or ``CNNFeatureExtractor`` (``is_gaussian`` tells which).
    gt_vae: the frozen GT-VAE for the PaS target and the decoded estimate (VAE methods), or None.
    rl_encoder: a ``CNNFeatureExtractor`` of the same input whose features the policy reads
        beside z (``model.rl_features``), or None.
    """

    def __init__(self, encoder: nn.Module, state_dim: int, *, state_embed: int = 16,
                 rnn_input: int = 64, rnn_hidden: int = 128, actor_hidden: int = 128,
                 critic_hidden=(128, 32), init_log_std: float = 0.0,
                 gt_vae: Optional[GTVAE] = None, rl_encoder: Optional[nn.Module] = None,
                 action_squash: Optional[LimitSquash] = None,
                 state_frame: Optional[nn.Module] = None, prior: bool = False):
        super().__init__()
        self.prior = bool(prior)
        self.encoder = encoder
        self.rl_encoder = rl_encoder
        self.action_squash = action_squash
        self.is_gaussian = bool(encoder.is_gaussian)
        self.in_channels = int(encoder.in_channels)
        self.latent_dim = int(encoder.latent_dim)
        self.reads_dim = self.latent_dim + (0 if rl_encoder is None else int(rl_encoder.latent_dim))
        self.state_dim = int(state_dim)
        self.rnn_hidden = int(rnn_hidden)
        # model.state_frame (models/state.py): the state the embedding reads; None: as given.
        self.state_frame = state_frame if state_frame is not None else nn.Identity()
        extra = int(getattr(state_frame, "out_extra", 0))
        self.state_embed = init_orthogonal(nn.Linear(state_dim + extra, state_embed))
        self.rnn_in = init_orthogonal(nn.Linear(state_embed + self.reads_dim, rnn_input))
        self.gru = nn.GRU(rnn_input, rnn_hidden)
        for name, p in self.gru.named_parameters():
            if "weight" in name:
                nn.init.orthogonal_(p)
            else:
                nn.init.zeros_(p)
        self.rnn_out = init_orthogonal(nn.Linear(rnn_hidden, rnn_hidden))
        self.actor = _mlp([rnn_hidden, actor_hidden, actor_hidden])
        self.critic = _mlp([rnn_hidden, *critic_hidden])
        self.critic_linear = init_orthogonal(nn.Linear(critic_hidden[-1], 1))
        self.action_mean = init_orthogonal(nn.Linear(actor_hidden, ACTION_DIM), gain=1.0)
        if self.prior:  # the mean starts at the prior's action
            nn.init.zeros_(self.action_mean.weight)
            nn.init.zeros_(self.action_mean.bias)
            init_log_std = math.log(PRIOR_INIT_STD)
        self.log_std = nn.Parameter(torch.full((ACTION_DIM,), float(init_log_std)))
        self.gt_vae = gt_vae
        if gt_vae is not None:
            gt_vae.requires_grad_(False)
            gt_vae.eval()
        self.eval()

    # ---- modes ----------------------------------------------------------------------------------

    def train(self, mode: bool = True):
        super().train(mode)
        if self.gt_vae is not None:
            self.gt_vae.eval()  # frozen: BatchNorm statistics must never drift
        return self

    def policy_parameters(self):
        """Every trainable parameter (the frozen GT-VAE excluded)."""
        return [p for n, p in self.named_parameters() if not n.startswith("gt_vae.")]

    @torch.no_grad()
    def refresh_norm_stats(self, grids: torch.Tensor, reset: bool = False) -> None:
        """Updates the encoders' BatchNorm running statistics from `grids` (M, C, H, W).

        reset: forget the old statistics and take exactly those of this batch (start of training).
        """
        encoders = [e for e in (self.encoder, self.rl_encoder) if e is not None]
        bns = [m for e in encoders for m in e.modules()
               if isinstance(m, nn.modules.batchnorm._BatchNorm)]
        saved = [m.momentum for m in bns]
        for m in bns:
            if reset:
                m.reset_running_stats()
                m.momentum = None  # cumulative average: this batch's statistics
        for e in encoders:
            e.train()
            e(grids)
            e.eval()
        for m, mom in zip(bns, saved):
            m.momentum = mom

    # ---- pieces ---------------------------------------------------------------------------------

    def latent(self, grid: torch.Tensor, noise: Optional[torch.Tensor] = None,
               deterministic: bool = False):
        """grid (M, C, H, W) -> (z, mu, logvar, noise); CNN encoders give logvar = noise = None."""
        mu, logvar = self.encoder(grid)
        if not self.is_gaussian or deterministic:
            return mu, mu, logvar, None
        if noise is None:
            noise = torch.randn_like(mu)
        return mu + torch.exp(0.5 * logvar) * noise, mu, logvar, noise

    def reads(self, grid: torch.Tensor, z: torch.Tensor, detach_latent: bool = False):
        """The policy's input x for grids (M, C, H, W) and their latent z (M, L): z, or [c, z]
        with the RL's own CNN features c. detach_latent: no RL gradient reaches z's encoder."""
        z = z.detach() if detach_latent else z
        if self.rl_encoder is None:
            return z
        return torch.cat([self.rl_encoder(grid)[0], z], dim=1)

    def core(self, z: torch.Tensor, state: torch.Tensor, hidden: torch.Tensor,
             episode_start: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: x (B, reads_dim) the policy's input (``reads``), state (B, S), hidden
        (B, H), episode_start (B,) -> (f, hidden)."""
        x = F.relu(self.rnn_in(torch.cat([self.state_embed(self.state_frame(state)), z], dim=1)))
        h = hidden * (1.0 - episode_start).unsqueeze(1)
        out, h = self.gru(x.unsqueeze(0), h.unsqueeze(0))
        return self.rnn_out(out[0]), h[0]

    def sequence_features(self, z: torch.Tensor, state: torch.Tensor, hidden0: torch.Tensor,
                          episode_start: torch.Tensor) -> torch.Tensor:
        """``core`` over whole sequences: x (T, B, reads_dim), state (T, B, S) -> f (T, B, H).

        The same function as calling ``core`` once per step, computed faster: the layers before
        and after the GRU run on all T x B frames at once, and the GRU runs over each stretch
        between two steps where some env starts an episode in one call (the state is zeroed
        for the envs that start one there). A 32-step rollout has only a few such steps.
        """
        T, B = state.shape[:2]
        x = F.relu(self.rnn_in(torch.cat([self.state_embed(self.state_frame(state)), z], dim=2)))
        inner = (torch.nonzero(episode_start[1:].any(dim=1)).flatten() + 1).tolist()
        starts = [0, *inner, T]
        h = hidden0.unsqueeze(0)
        outs = []
        for a, b in zip(starts[:-1], starts[1:]):
            h = h * (1.0 - episode_start[a]).view(1, B, 1)
            out, h = self.gru(x[a:b], h)
            outs.append(out)
        return self.rnn_out(torch.cat(outs))

    def critic_value(self, f: torch.Tensor) -> torch.Tensor:
        """V from f (B, H)."""
        return self.critic_linear(self.critic(f)).squeeze(-1)

    def heads(self, f: torch.Tensor, prior: Optional[torch.Tensor] = None):
        """f (B, H) and the prior's sample p (B, 2) (``prior`` models) -> (action mean (B, 2),
        value (B,))."""
        mean = self.action_mean(self.actor(f))
        if self.prior:
            if prior is None:
                raise ValueError("this policy corrects obs-orca (model.prior): pass obs-orca's "
                                 "action in each state as prior")
            mean = mean + prior
        return mean, self.critic_value(f)

    def sample_of(self, action: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The distribution's sample (N, 2) that gives the env's `action` (N, 2) in `state`: its
        preimage under the squash (``LimitSquash.preimage``), the action itself unsquashed. How a
        prior's or a teacher's action enters the policy."""
        squash = self.action_squash
        return action if squash is None else squash.preimage(action, state)

    def distribution(self, mean: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))

    # ---- acting and the PPO pass ----------------------------------------------------------------

    def step(self, grid: torch.Tensor, state: torch.Tensor, hidden: torch.Tensor,
             episode_start: torch.Tensor, deterministic: bool = False,
             prior: Optional[torch.Tensor] = None) -> dict:
        """One acting step for a batch of envs. Returns action (the env's), raw_action (the
        distribution's sample, what the PPO pass evaluates; the action itself unless squashed),
        logprob (of the applied action), value, hidden, noise, the latent mean mu and sample z,
        and x, the policy's input. prior (N, 2): the prior's sample (``prior`` models)."""
        z, mu, logvar, noise = self.latent(grid, deterministic=deterministic)
        x = self.reads(grid, z)
        f, h = self.core(x, state, hidden, episode_start)
        mean, value = self.heads(f, prior)
        dist = self.distribution(mean)
        raw = mean if deterministic else dist.sample()
        logprob = dist.log_prob(raw).sum(-1)
        action = raw
        if self.action_squash is not None:
            logprob = logprob - self.action_squash.log_det(raw)
            action = self.action_squash(raw, state)
        return {"action": action, "raw_action": raw, "logprob": logprob, "value": value,
                "hidden": h, "noise": noise, "mu": mu, "z": z, "x": x}

    def value(self, grid, state, hidden, episode_start, noise=None) -> torch.Tensor:
        """V for one batch of observations (truncation bootstrap)."""
        z, _, _, _ = self.latent(grid, noise=noise)
        f, _ = self.core(self.reads(grid, z), state, hidden, episode_start)
        return self.critic_value(f)

    def evaluate(self, grid: torch.Tensor, state: torch.Tensor, hidden0: torch.Tensor,
                 episode_start: torch.Tensor, actions: torch.Tensor,
                 noise: Optional[torch.Tensor] = None,
                 latents: Optional[torch.Tensor] = None, detach_latent: bool = False,
                 prior: Optional[torch.Tensor] = None) -> dict:
        """Re-runs whole sequences for the PPO loss.

        grid (T, B, C, H, W), state (T, B, S), hidden0 (B, H) the hidden state before step 0,
        episode_start (T, B) 1 where step t begins an episode (hidden reset before it),
        actions (T, B, 2) the raw actions (``step``'s raw_action), noise (T, B, L) the latent
        noise drawn while acting (VAE encoders).
        latents (T, B, reads_dim): the policy's inputs x while acting; given, the encoders are
        skipped (no RL gradient reaches them) and z, mu, logvar come back as None.
        detach_latent: the policy acts on z as given (no RL gradient reaches the encoder); z, mu
        and logvar still come back with theirs for the auxiliary losses.
        prior (T, B, 2): the prior's sample stored while acting (``prior`` models).
        Returns logprob, entropy, value (T, B), the action mean (T, B, 2) and z, mu, logvar
        (T*B, L) for the auxiliary losses.
        """
        T, B = state.shape[:2]
        if latents is None:
            flat_noise = None if noise is None else noise.reshape(T * B, -1)
            flat = grid.reshape(T * B, *grid.shape[2:])
            z, mu, logvar, _ = self.latent(flat, noise=flat_noise)
            zs = self.reads(flat, z, detach_latent).view(T, B, -1)
        else:
            z = mu = logvar = None
            zs = latents
        feats = self.sequence_features(zs, state, hidden0, episode_start)
        mean, value = self.heads(feats.reshape(T * B, -1),
                                 None if prior is None else prior.reshape(T * B, -1))
        dist = self.distribution(mean)
        raw = actions.reshape(T * B, -1)
        logprob = dist.log_prob(raw).sum(-1)
        if self.action_squash is not None:
            logprob = logprob - self.action_squash.log_det(raw)
        entropy = dist.entropy().sum(-1)  # of the Gaussian on u when squashed
        return {"logprob": logprob.view(T, B), "entropy": entropy.view(T, B),
                "value": value.view(T, B), "mean": mean.view(T, B, -1),
                "z": z, "mu": mu, "logvar": logvar}

    # ---- the frozen GT-VAE ----------------------------------------------------------------------

    @torch.no_grad()
    def gt_latent(self, gt: torch.Tensor) -> torch.Tensor:
        """The PaS target: mean latent of the frozen GT encoder for G_t (M, 1, H, W)."""
        return self.gt_vae.encoder(gt)[0]

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """The frozen GT decoder: z (M, L) -> (M, 1, H, W). Differentiable in z."""
        return self.gt_vae.decoder(z)


class OnRobotPolicy(nn.Module):
    """Exactly the deterministic on-robot computation, for TorchScript export.

    forward(grid (1, T, H, W) float values in {0, 0.5, 1}, state (1, S), hidden (1, rnn_hidden))
    -> (action (1, 2) desired velocity before the env's / driver's limits, new hidden); with
    ``model.action_dist: squashed`` the action is already inside them (models/actions.py).
    The last ``in_channels`` frames of `grid` are used (1 for the single-frame methods). The
    caller resets `hidden` to zeros at the start of an episode. Shares the agent's parameters and
    runs in eval mode (BatchNorm with running statistics, latent mean). A policy that corrects
    obs-orca (``model.prior``) takes obs-orca's action as a fourth input: ``OnRobotPriorPolicy``.
    """

    def __init__(self, model: RecurrentActorCritic):
        super().__init__()
        if model.prior and not isinstance(self, OnRobotPriorPolicy):
            raise ValueError("a policy that corrects obs-orca (model.prior) takes obs-orca's "
                             "action as an input: OnRobotPriorPolicy (Agent.on_robot_module)")
        self.in_channels = model.in_channels
        self.encoder = model.encoder
        self.rl_encoder = model.rl_encoder
        self.state_frame = model.state_frame
        self.state_embed = model.state_embed
        self.rnn_in = model.rnn_in
        self.gru = model.gru
        self.rnn_out = model.rnn_out
        self.actor = model.actor
        self.action_mean = model.action_mean
        self.action_squash = model.action_squash
        self.eval()

    def mean(self, grid: torch.Tensor, state: torch.Tensor,
             hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The actor's mean output (before a prior and the squash) and the new hidden state."""
        c = self.in_channels
        x = grid[:, grid.shape[1] - c:]
        z = self.encoder(x)[0]
        if self.rl_encoder is not None:
            z = torch.cat([self.rl_encoder(x)[0], z], dim=1)
        u = F.relu(self.rnn_in(torch.cat([self.state_embed(self.state_frame(state)), z], dim=1)))
        out, h = self.gru(u.unsqueeze(0), hidden.unsqueeze(0))
        return self.action_mean(self.actor(self.rnn_out(out[0]))), h[0]

    def forward(self, grid: torch.Tensor, state: torch.Tensor,
                hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        action, h = self.mean(grid, state, hidden)
        if self.action_squash is not None:
            action = self.action_squash(action, state)
        return action, h


class OnRobotPriorPolicy(OnRobotPolicy):
    """``OnRobotPolicy`` of a policy that corrects obs-orca (``model.prior``).

    forward(grid, state, hidden, prior (1, 2) obs-orca's action in this state in the env's units:
    holonomic the desired velocity (vx, vy) [m/s], unicycle (dv [m/s], dtheta [rad]); on the
    robot observation_t.obs_orca_action) -> (action, new hidden): the mean is the prior's sample
    (``LimitSquash.preimage``, as ``Agent.act`` computes it; the action itself without a squash)
    plus the actor's output, then the squash.
    """

    def forward(self, grid: torch.Tensor, state: torch.Tensor, hidden: torch.Tensor,
                prior: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        action, h = self.mean(grid, state, hidden)
        if self.action_squash is not None:
            action = action + self.action_squash.preimage(prior, state)
            action = self.action_squash(action, state)
        else:
            action = action + prior
        return action, h
