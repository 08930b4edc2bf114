"""Networks of SPEC section 4: the GT-VAE, the PaS encoder, the plain CNN feature extractors and
the recurrent actor-critic; ``build_model`` assembles the one a method needs."""

from __future__ import annotations

from pas.config import Config, ConfigError
from pas.learn.models.actions import LimitSquash, squash_for
from pas.learn.models.encoders import CNNFeatureExtractor, PaSEncoder
from pas.learn.models.policy import OnRobotPolicy, OnRobotPriorPolicy, RecurrentActorCritic
from pas.learn.models.state import RobotFrame
from pas.learn.models.vae import GTVAE, Decoder, GaussianEncoder, elbo_loss, gaussian_kl

__all__ = ["GTVAE", "Decoder", "GaussianEncoder", "PaSEncoder", "CNNFeatureExtractor",
           "RecurrentActorCritic", "OnRobotPolicy", "OnRobotPriorPolicy", "METHOD_MODELS",
           "build_model", "input_channels", "state_dim", "elbo_loss", "gaussian_kl",
           "check_method", "LimitSquash", "squash_for"]

# method -> (model.encoder, model.grid_input, model.sequence) of the paper's table.
METHOD_MODELS = {
    "obs-fe": ("cnn", "obs", False),
    "gt-fe": ("cnn", "gt", False),
    "seq-obs-fe": ("cnn", "obs", True),
    "seq-gt-fe": ("cnn", "gt", True),
    "pas-vae": ("vae", "obs", True),
    "seq-gt-vae": ("vae", "gt", True),
}


def check_method(cfg: Config) -> None:
    """Raises ConfigError when the model keys contradict ``method`` or the env cannot feed it."""
    if cfg.method not in METHOD_MODELS:
        raise ConfigError(f"method: '{cfg.method}' is model-based, it has no learned policy "
                          f"(learned methods: {', '.join(METHOD_MODELS)})")
    want = METHOD_MODELS[cfg.method]
    got = (cfg.model.encoder, cfg.model.grid_input, cfg.model.sequence)
    if want != got:
        raise ConfigError(f"method '{cfg.method}' needs model.encoder/grid_input/sequence = "
                          f"{want}, the config has {got}")
    if cfg.model.sequence and cfg.model.grid_input == "gt" and cfg.env.gt_frames < 2:
        raise ConfigError(f"method '{cfg.method}' stacks ground-truth grids: set env.gt_frames "
                          f"(e.g. 4), got {cfg.env.gt_frames}")
    if cfg.model.sequence and cfg.model.grid_input == "obs" and cfg.env.obs_frames < 2:
        raise ConfigError(f"method '{cfg.method}' stacks observation grids: env.obs_frames must "
                          f"be > 1, got {cfg.env.obs_frames}")


def input_channels(cfg: Config) -> int:
    """Frames the encoder reads: the stack (T_O or gt_frames) or the current frame only."""
    if not cfg.model.sequence:
        return 1
    return cfg.env.obs_frames if cfg.model.grid_input == "obs" else cfg.env.gt_frames


def state_dim(cfg: Config) -> int:
    return 7 if cfg.env.scenario.kinematics == "unicycle" else 4


def build_model(cfg: Config) -> RecurrentActorCritic:
    """Randomly initialised model for ``cfg.method`` (GT-VAE included, not loaded)."""
    check_method(cfg)
    m = cfg.model
    c_in = input_channels(cfg)
    size = cfg.env.grid.size
    if m.state_frame == "robot" and cfg.env.scenario.kinematics != "unicycle":
        raise ConfigError("model.state_frame: 'robot' is for the unicycle (a holonomic robot's "
                          "heading is always 0: its state is in the robot's frame already)")
    if m.rl_features and m.encoder != "vae":
        raise ConfigError(f"model.rl_features: method {cfg.method} reads its grids through a CNN "
                          f"already; it is for the VAE encoders")
    try:
        if m.encoder == "vae":
            encoder = PaSEncoder(c_in, m.channels, m.latent_dim, grid_size=size)
            gt_vae = GTVAE(m.channels, m.latent_dim, grid_size=size)
        else:
            encoder = CNNFeatureExtractor(c_in, m.channels, m.latent_dim, grid_size=size)
            gt_vae = None
        rl_encoder = None
        if m.rl_features:
            rl_encoder = CNNFeatureExtractor(c_in, m.channels, m.latent_dim, grid_size=size)
    except ValueError as e:  # the geometry rule of pas.learn.models.vae
        raise ConfigError(f"env.grid.size {size}, model.channels {list(m.channels)}: {e}") from None
    return RecurrentActorCritic(encoder, state_dim(cfg), state_embed=m.state_embed,
                                rnn_input=m.rnn_input, rnn_hidden=m.rnn_hidden,
                                actor_hidden=m.actor_hidden, critic_hidden=m.critic_hidden,
                                gt_vae=gt_vae, rl_encoder=rl_encoder,
                                action_squash=squash_for(cfg),
                                state_frame=RobotFrame() if m.state_frame == "robot" else None,
                                prior=bool(m.prior))
