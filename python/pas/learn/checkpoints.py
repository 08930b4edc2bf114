"""What a training run keeps on disk: checkpoints, the top-k folder, RNG state, progress.csv.

A run folder holds ``latest.pt`` (resumable: model, optimiser, counters, RNG states, the
collector's episodes in flight), ``best.pt`` (best validation success), ``top/step_*.pt`` (the k
best validations, ``train.keep_top``) and ``progress.csv`` (one row per logged update,
``PROGRESS_FIELDS``). Every file is written atomically (tmp + fsync + rename), so a kill at any
moment leaves the previous version or the new one.
"""

from __future__ import annotations

import csv
import io
import pickle
import sys
from pathlib import Path

import numpy as np
import torch

from pas.util import PasError, atomic_write_bytes

__all__ = ["PROGRESS_FIELDS", "TIMING_FIELDS", "ProgressLog", "RunCheckpoints", "TopCheckpoints",
           "all_finite", "load_checkpoint", "prepare_out_dir", "rng_state", "save_checkpoint",
           "set_rng_state", "top_name"]

PROGRESS_FIELDS = ["update", "global_step", "wall_time", "fps", "success_rate", "collision_rate",
                   "timeout_rate", "episode_return", "episode_length", "train_reward",
                   "policy_loss", "value_loss", "entropy", "pas_loss", "kl", "est_loss",
                   "approx_kl", "clipfrac", "grad_steps", "log_std", "lr", "nonfinite_skips",
                   "val_success_rate", "val_collision_rate", "val_timeout_rate", "val_return",
                   "imitation_loss"]
# The columns that depend on the machine's speed, not on the run's numbers.
TIMING_FIELDS = ("wall_time", "fps")


def prepare_out_dir(out: Path) -> None:
    """Creates `out` and proves it is writable now rather than after an hour of training."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_probe"
        probe.write_bytes(b"ok")
        probe.unlink()
        # Temporaries of atomic writes (``.NAME.XXXX.tmp``) cut short by a kill: never read,
        # so they can only pile up. One run owns its folder, so none of them is in flight.
        stale = sorted(out.glob(".*.tmp")) + sorted((out / "top").glob(".*.tmp"))
        for p in stale:
            p.unlink()
    except OSError as e:
        raise PasError(f"output folder {out} is not writable: {e.strerror or e}") from None
    if stale:
        print(f"pas.train: removed {len(stale)} unfinished temporary file(s) from {out}",
              file=sys.stderr)


def all_finite(state_dict: dict) -> bool:
    return all(torch.isfinite(v).all() for v in state_dict.values() if v.is_floating_point())


def save_checkpoint(path: Path, payload: dict) -> None:
    """torch.save to memory, then an atomic replace (tmp + fsync + os.replace)."""
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: Path, device="cpu") -> dict:
    """A checkpoint written by ``save_checkpoint`` (tensors and plain values only)."""
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except (OSError, RuntimeError, pickle.UnpicklingError, EOFError) as e:
        raise PasError(f"{path}: cannot read: {e}") from None
    if not isinstance(ckpt, dict) or "model" not in ckpt:
        raise PasError(f"{path}: not a pas.train checkpoint")
    return ckpt


def top_name(global_step: int) -> str:
    return f"step_{global_step:09d}.pt"


class TopCheckpoints:
    """The weights of the k best validations in ``DIR/top/`` (ranked by success, then by step:
    on a tie the later, more trained policy stays). The folder itself is the state, so a resumed
    run carries on with it; files from after the resumed step belong to an abandoned future and
    are removed."""

    def __init__(self, folder: Path, k: int, resumed_step: int | None = None):
        self.folder, self.k = folder, k
        self.ranked: list[tuple[float, int]] = []
        if k <= 0:
            return
        folder.mkdir(exist_ok=True)
        for p in sorted(folder.glob("step_*.pt")):
            ckpt = torch.load(p, map_location="cpu", weights_only=True)
            step = int(ckpt["global_step"])
            if resumed_step is None or step > resumed_step:
                p.unlink()  # a fresh run, or after the checkpoint resumed from
            else:
                self.ranked.append((float(ckpt["val"]["success_rate"]), step))
        self.ranked.sort(reverse=True)

    def offer(self, score: float, payload: dict) -> bool:
        """Keeps `payload` if it ranks among the k best; drops the one it displaces."""
        if self.k <= 0:
            return False
        entry = (score, int(payload["global_step"]))
        ranked = sorted(self.ranked + [entry], reverse=True)
        if entry not in ranked[: self.k]:
            return False
        save_checkpoint(self.folder / top_name(entry[1]), payload)
        for _, step in ranked[self.k:]:
            (self.folder / top_name(step)).unlink(missing_ok=True)
        self.ranked = ranked[: self.k]
        return True


class RunCheckpoints:
    """``best.pt``, ``top/`` and ``latest.pt`` of one run folder.

    `resumed` is the checkpoint a resumed run continues from (its ``best_val`` and step), else
    None."""

    def __init__(self, out: Path, keep_top: int, resumed: dict | None = None):
        self.out = out
        self.best_val = float(resumed["best_val"]) if resumed else -1.0
        self.top = TopCheckpoints(out / "top", keep_top,
                                  int(resumed["global_step"]) if resumed else None)

    def validated(self, model_state: dict, update: int, global_step: int, val: dict) -> None:
        """Keeps the validated weights as best.pt when they beat every earlier validation,
        and in top/ when they rank among the k best. Non-finite weights are never written."""
        if not all_finite(model_state):
            return
        weights = {"model": model_state, "update": update, "global_step": global_step,
                   "val": val}
        score = val["success_rate"]
        if score > self.best_val:
            self.best_val = score
            save_checkpoint(self.out / "best.pt", weights)
        self.top.offer(score, weights)

    def save_latest(self, payload: dict) -> bool:
        """Writes latest.pt (payload plus ``best_val``) unless its weights are not finite."""
        if not all_finite(payload["model"]):
            return False
        save_checkpoint(self.out / "latest.pt", {**payload, "best_val": self.best_val})
        return True


def rng_state(generator: torch.Generator | None = None) -> dict:
    """torch's and numpy's global RNG states (and CUDA's, and `generator`'s when given)."""
    np_state = np.random.get_state()
    out = {"torch": torch.get_rng_state(),
           "numpy_keys": torch.from_numpy(np_state[1].astype(np.int64)),
           "numpy_pos": int(np_state[2]), "numpy_has_gauss": int(np_state[3]),
           "numpy_cached": float(np_state[4])}
    if torch.cuda.is_available():
        out["cuda"] = torch.cuda.get_rng_state_all()
    if generator is not None:
        out["generator"] = generator.get_state()
    return out


def set_rng_state(s: dict, generator: torch.Generator | None = None) -> None:
    torch.set_rng_state(s["torch"])
    np.random.set_state(("MT19937", s["numpy_keys"].numpy().astype(np.uint32), s["numpy_pos"],
                         s["numpy_has_gauss"], s["numpy_cached"]))
    if "cuda" in s and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(s["cuda"])
    if generator is not None and "generator" in s:
        generator.set_state(s["generator"])


class ProgressLog:
    """``progress.csv``: created with its header for a new run; for a resumed one, the rows
    logged after the checkpoint are dropped (they will be logged again)."""

    def __init__(self, path: Path, resumed_update: int | None = None):
        self.path = path
        if resumed_update is None or not path.exists():
            with open(path, "w", newline="") as fh:
                csv.writer(fh).writerow(PROGRESS_FIELDS)
            return
        with open(path, newline="") as fh:
            kept = [r for r in csv.DictReader(fh) if int(r["update"]) <= resumed_update]
        text = io.StringIO()
        writer = csv.DictWriter(text, PROGRESS_FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(kept)
        atomic_write_bytes(path, text.getvalue().encode())

    def append(self, row: dict) -> None:
        with open(self.path, "a", newline="") as fh:
            csv.DictWriter(fh, PROGRESS_FIELDS, extrasaction="ignore").writerow(row)

    def rows(self) -> list[dict]:
        with open(self.path, newline="") as fh:
            return list(csv.DictReader(fh))
