"""The grid geometry option of the learner: 50 x 50 cells of 0.2 m over the paper's 10 m, with
one conv block fewer (50 -> 25 -> 12 -> 6 -> 3, the same 3 x 3 flatten as 100 with 5 blocks).
Builds, trains one update, validates, and refuses a GT-VAE of another grid size."""

import numpy as np
import pytest
import torch

from pas.config import ConfigError, load_config
from pas.learn.agent import build_agent, load_agent, load_gt_vae_weights, validation_scores
from pas.learn.models import GTVAE, build_model
from pas.learn.pretrain import save_gt_vae
from pas.learn.train import train
from pas.sim.envs import CrowdVectorEnv

COARSE = ["env.grid.size=50", "env.grid.resolution=0.2", "model.channels=[4,4,8,4]",
          "train.torch_threads=1"]
TINY_RUN = ["ppo.num_envs=4", "ppo.num_steps=16", "ppo.num_minibatches=2",
            "ppo.update_epochs=2", "ppo.total_steps=64", "eval.val_episodes=2",
            "eval.num_envs=2", "train.val_interval=1", "train.checkpoint_interval=1"]


def _cfg(*extra):
    return load_config(["configs/quick.yaml"], [*COARSE, *extra])


def test_models_follow_the_grid_size():
    cfg = _cfg()
    model = build_model(cfg)
    assert model.encoder.grid_size == 50 and model.gt_vae.grid_size == 50
    grids = torch.rand(3, 4, 50, 50)
    mu, logvar = model.encoder(grids)
    assert mu.shape == logvar.shape == (3, cfg.model.latent_dim)
    assert model.decode(mu).shape == (3, 1, 50, 50)
    # the same flatten as the paper geometry: 3 x 3 after the last block
    assert model.encoder.fc.in_features == 4 * 3 * 3


def test_too_many_blocks_for_the_grid_is_a_config_error():
    with pytest.raises(ConfigError, match="env.grid.size 8"):
        build_model(load_config(["configs/quick.yaml"], ["env.grid.size=8"]))


def test_one_update_and_validation_at_50_cells(tmp_path):
    cfg = _cfg(*TINY_RUN, f"ppo.gt_vae={tmp_path / 'gt.pt'}")
    torch.manual_seed(0)
    save_gt_vae(GTVAE(cfg.model.channels, cfg.model.latent_dim, grid_size=50), tmp_path / "gt.pt")
    result = train(cfg, tmp_path / "run")
    assert result["global_step"] == 64 and result["row"]["val_success_rate"] is not None
    agent = load_agent(tmp_path / "run")
    env = CrowdVectorEnv(2, agent.config.env, seed_base=10, copy=True)
    obs, _ = env.reset(seed=10)
    assert obs["grid"].shape[-2:] == (50, 50)
    assert agent.decode(obs).shape == (2, 50, 50)
    scores = validation_scores(agent, env, 2, 10)
    assert 0.0 <= scores["success_rate"] <= 1.0 and np.isfinite(scores["return"])


def test_a_gt_vae_of_another_grid_size_is_refused(tmp_path):
    paper_grid = GTVAE((4, 4, 8, 4), 128, grid_size=100)  # 100 -> 6 x 6 with 4 blocks
    save_gt_vae(paper_grid, tmp_path / "gt.pt")
    agent = build_agent(_cfg(), load_gt_vae=False)
    with pytest.raises(ConfigError, match="trained on 100 x 100 grids.*env.grid.size 50"):
        load_gt_vae_weights(agent.model.gt_vae, tmp_path / "gt.pt")
