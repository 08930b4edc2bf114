"""GT-VAE pre-training's epoch loop (``pas.learn.pretrain.fit_vae``): the best validation
weights are kept, a flat validation loss stops the run, the training frames/s are reported."""

from dataclasses import replace

import torch

from pas.config import load_config
from pas.learn.models import GTVAE
from pas.learn.pretrain import fit_vae


def _data(n: int, size: int = 50) -> torch.Tensor:
    g = torch.Generator().manual_seed(n)
    frames = torch.zeros(n, 1, size, size, dtype=torch.uint8)
    for i in range(n):  # a few occupied blocks on free space: something to learn
        for _ in range(3):
            r, c = torch.randint(0, size - 4, (2,), generator=g).tolist()
            frames[i, 0, r:r + 3, c:c + 3] = 2
    return frames


def _fit(tmp_path, **pretrain):
    torch.manual_seed(0)
    pc = replace(load_config([], []).pretrain, batch_size=16, **pretrain)
    model = GTVAE((4, 4, 8, 4), 16, grid_size=50)
    data = {"train": _data(64), "val": _data(32)}
    return model, fit_vae(model, data, pc, torch.device("cpu"), tmp_path,
                          torch.Generator().manual_seed(0))


def test_every_epoch_runs_without_patience_and_the_best_weights_are_saved(tmp_path):
    model, out = _fit(tmp_path, epochs=3, patience=0)
    assert out["epochs_run"] == 3 and out["stopped"] == "max epochs"
    assert out["train_frames_per_s"] > 0 and out["train_s"] > 0
    saved = torch.load(tmp_path / "gt_vae.pt", weights_only=True)
    assert saved["epoch"] == out["best_epoch"]
    assert saved["val_loss"] == out["best_val_loss"] <= out["val"]["loss"]
    assert all(torch.equal(saved["model"][k], v) for k, v in out["best_state"].items())
    assert (tmp_path / "reconstructions.png").is_file()


def test_a_flat_validation_loss_stops_the_run(tmp_path):
    # an improvement must be 99% to count: the second epoch is "flat", patience 1 stops there
    _, out = _fit(tmp_path, epochs=10, patience=1, min_delta=0.99)
    assert out["epochs_run"] == 2
    assert out["stopped"] == "validation loss flat for 1 epochs"
    # with a reachable threshold (any improvement) it goes on while the loss falls
    _, out = _fit(tmp_path, epochs=4, patience=2, min_delta=0.0)
    assert out["epochs_run"] >= 3


def test_config_files_apply_in_order_like_pas_train():
    from pas.learn.pretrain import cli_overrides, parse_args

    args = parse_args(["--config", "configs/gt_vae_fast_converged.yaml", "--config",
                       "configs/turtlebot.yaml", "--out", "x", "--epochs", "3"])
    cfg = load_config(args.config, cli_overrides(args))
    assert cfg.env.grid.size == 50 and cfg.env.scenario.kinematics == "unicycle"
    assert cfg.pretrain.epochs == 3 and cfg.pretrain.patience == 5


def test_resume_goes_on_exactly(tmp_path):
    """Two epochs, a resume from latest.pt to four: the weights, the best epoch and the losses
    of an uninterrupted four-epoch run."""
    from pas.learn.checkpoints import load_checkpoint
    whole, out = _fit(tmp_path / "whole", epochs=4, patience=0)
    _fit(tmp_path / "part", epochs=2, patience=0)
    latest = load_checkpoint(tmp_path / "part" / "latest.pt")
    assert latest["epoch"] == 2 and latest["stopped"] == "max epochs"
    torch.manual_seed(123)  # the resumed run must not depend on the global RNG it starts with
    pc = replace(load_config([], []).pretrain, batch_size=16, epochs=4, patience=0)
    model = GTVAE((4, 4, 8, 4), 16, grid_size=50)
    data = {"train": _data(64), "val": _data(32)}
    res = fit_vae(model, data, pc, torch.device("cpu"), tmp_path / "part",
                  torch.Generator().manual_seed(0), resume=dict(latest, stopped=""))
    assert res["epochs_run"] == 4 and res["best_epoch"] == out["best_epoch"]
    assert res["val"] == out["val"] and res["best_val_loss"] == out["best_val_loss"]
    for k, v in whole.state_dict().items():
        assert torch.equal(v, model.state_dict()[k]), k
    # a finished run resumed does nothing more
    done = load_checkpoint(tmp_path / "part" / "latest.pt")
    again = fit_vae(GTVAE((4, 4, 8, 4), 16, grid_size=50), data, pc, torch.device("cpu"),
                    tmp_path / "part", torch.Generator().manual_seed(0), resume=done)
    assert again["epochs_run"] == 4 and again["best_val_loss"] == out["best_val_loss"]


def test_reconstruction_is_scores_blank_and_perfect_decodes():
    from pas.learn.pretrain import reconstruction_is

    class Echo(torch.nn.Module):  # a perfect decoder: the frame itself
        def forward(self, x):
            return x, None, None

    class Blank(torch.nn.Module):  # everything free
        def forward(self, x):
            return torch.zeros_like(x), None, None

    frames = _data(10)
    good = reconstruction_is(Echo(), frames, torch.device("cpu"))
    assert good["is_occupied_free"] == 0.0 and good["blank_share"] == 0.0
    bad = reconstruction_is(Blank(), frames, torch.device("cpu"))
    from pas.eval.metrics import image_similarity
    empty = image_similarity(torch.zeros(50, 50).numpy(), frames[0, 0].numpy())["occupied"]
    assert bad["is_occupied"] == float(empty) > 0
    assert bad["blank_share"] == 1.0 and bad["frames"] == 10


def _main(tmp_path, name, *extra):
    from pas.learn.pretrain import main

    out = tmp_path / name
    main(["--out", str(out), "--config", "configs/gt_vae_fast.yaml", "--set",
          "pretrain.train_episodes=3", "pretrain.val_episodes=2", "pretrain.test_episodes=2",
          "pretrain.epochs=1", "model.channels=[4,4,8,4]", "model.latent_dim=16", *extra])
    return torch.load(out / "gt_vae.pt", weights_only=True)["model"]


def test_init_starts_from_another_gt_vae_and_refuses_a_mismatch(tmp_path):
    import pytest

    from pas.util import PasError

    first = _main(tmp_path, "a")
    # From a's weights at a vanishing learning rate: the convolutions stay a's.
    tuned = _main(tmp_path, "b", f"pretrain.init={tmp_path / 'a' / 'gt_vae.pt'}",
                  "pretrain.learning_rate=1e-12", "env.scenario.num_humans=[2,9]")
    fresh = _main(tmp_path, "c", "pretrain.learning_rate=1e-12", "train.seed=1")
    convs = [k for k, v in first.items() if k.endswith("weight") and v.dim() == 4]
    assert convs and all(torch.allclose(tuned[k], first[k], atol=1e-6) for k in convs)
    assert not all(torch.allclose(fresh[k], first[k], atol=1e-6) for k in convs)
    with pytest.raises(PasError, match="pretrain.init"):  # another architecture
        _main(tmp_path, "d", f"pretrain.init={tmp_path / 'a' / 'gt_vae.pt'}",
              "model.latent_dim=8")
    with pytest.raises(PasError, match="pretrain.init"):
        _main(tmp_path, "e", f"pretrain.init={tmp_path / 'missing.pt'}")
    assert not (tmp_path / "d").exists() and not (tmp_path / "e").exists()
