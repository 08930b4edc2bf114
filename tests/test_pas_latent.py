"""bench/pas_latent.py on tiny untrained PaS-VAE agents: the report's figures and its refusals."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from test_evaluate import random_checkpoint  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("pas_latent", ROOT / "bench" / "pas_latent.py")
pas_latent = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pas_latent)


def _perturbed(src: Path, dst: Path, prefix: str) -> Path:
    """A copy of run `src` whose weights under `prefix` are shifted."""
    dst.mkdir()
    (dst / "config.yaml").write_bytes((src / "config.yaml").read_bytes())
    state = torch.load(src / "best.pt")
    for k, v in state["model"].items():
        if k.startswith(prefix) and v.is_floating_point():
            v.add_(0.1)
    torch.save(state, dst / "best.pt")
    return dst


def test_report_scores_every_encoder_against_o_t_and_the_ceiling(tmp_path):
    a = random_checkpoint(tmp_path / "a")
    b = _perturbed(a, tmp_path / "b", "encoder.")
    out = tmp_path / "latent.json"
    assert pas_latent.main(["--run", str(a), "--run", str(b), "--episodes", "2",
                            "--fit-epochs", "1", "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["frames"] > 0 and r["z_g_variance"] > 0
    names = list(r["runs"])
    assert names[:2] == [str(a), str(b)] and len(names) == 3 and names[2].startswith("fitted")
    for name, row in r["runs"].items():
        assert math.isfinite(row["r2"]) and row["r2"] == pytest.approx(
            1 - row["mse"] / r["z_g_variance"]), name
        assert row["is_occupied_free"] == pytest.approx(row["is_occupied"] + row["is_free"])
    assert r["runs"][str(a)]["mse"] != r["runs"][str(b)]["mse"]
    assert r["o_t"]["occluded_recall"] == 0.0  # O_t shows no hidden human by definition


def test_another_gt_vae_is_refused(tmp_path):
    a = random_checkpoint(tmp_path / "a")
    c = _perturbed(a, tmp_path / "c", "gt_vae.")
    with pytest.raises(pas_latent.PasError, match="another GT-VAE"):
        pas_latent.main(["--run", str(a), "--run", str(c), "--episodes", "2"])
