"""Export a trained policy to TorchScript for the robot, with metadata, sha256 and a parity check.

    python -m pas.export --checkpoint runs/pas_vae --out policy.ts

writes ``policy.ts`` (TorchScript of exactly the deterministic on-robot computation) and
``policy.ts.sha256`` beside it (``sha256sum`` format), both atomically. The TorchScript module is

    forward(grid uint8 (1, T, H, W) codes 0 free / 1 unknown / 2 occupied,
            state float32 (1, S), hidden float32 (1, rnn_hidden))
        -> (action float32 (1, 2), new hidden (1, rnn_hidden))

i.e. the code-to-value preprocessing (code / 2), the encoder's latent mean, the GRU step and the
actor's mean. The caller keeps `hidden` and zeroes it at the start of an episode. The action has
the env's meaning (holonomic: desired map-frame velocity; unicycle: (dv, dtheta) per step) before
the env's limits, which ``pas.infer`` applies (``action_to_command``) exactly as the env does.

A policy that corrects obs-orca (``model.prior: obs-orca``) takes obs-orca's action in the same
state as a fourth input,

    forward(grid, state, hidden, prior float32 (1, 2)) -> (action, new hidden)

in the env's action units (holonomic (vx, vy) [m/s], unicycle (dv [m/s], dtheta [rad])): on the
robot the driver's ``observation_t.obs_orca_action``, in the parity check the simulator's
``env.orca_actions(False, robot_orca)``. The driver's obs-orca knows no walls, so such a policy
trained with walls (``env.scenario.layout`` or ``obstacles``) is refused here.

A policy inside the obs-orca shield (``model.shield: obs-orca``, holonomic) is exported as any
other (its module gives the policy's action, the shield's preferred velocity) with ``shield:
"obs-orca"`` in its metadata: ``pas.infer`` then sends that action without the env's limits and
pas_driver applies the shield and then the limits, as the simulator's env does
(``ObsOrca::shield``). Trained with walls it is refused, as a prior is.

Metadata (``metadata.json`` inside the archive, so that the sha256 covers it) records the grid
shape and frames, the state layout, the kinematics and limits, the control period, the config
hash and the parity result; a policy that corrects obs-orca also ``prior: "obs-orca"`` and its
input (pas_driver then takes the robot ORCA's values from the metadata's config). It can be read without ``torch.jit.load`` (``read_metadata``), which
``pas.infer`` does only after the sha256 matched: a crafted TorchScript file can run code. It is
stored uncompressed (checked here), so that pas_driver reads the grid geometry from the same file
at start-up (cpp/ros/src/model_metadata.cc) and builds the grid the policy was trained on.

Parity: the exported module and the eager ``Agent.act(..., deterministic=True)`` are run side by
side, each carrying its own recurrent state, over observations recorded from the simulator
(several episodes, resets included); the export fails unless max |delta action| <= 1e-5.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import torch
from torch import nn

from pas.config import Config, config_hash, config_to_dict
from pas.util import atomic_write_bytes

__all__ = ["ExportedPolicy", "ExportedPriorPolicy", "export_policy", "GoalSeeker", "export_goal_seeker", "build_metadata", "parity_check",
           "record_observations", "verify_model_file", "read_metadata", "ModelFileError",
           "FORMAT", "FORMAT_VERSION", "PARITY_TOL"]

FORMAT = "pas-policy"
FORMAT_VERSION = 1
PARITY_TOL = 1e-5
METADATA_NAME = "metadata.json"

STATE_LAYOUT = {
    "holonomic": ["x - goal_x [m]", "y - goal_y [m]", "vx [m/s]", "vy [m/s]"],
    "unicycle": ["x - goal_x [m]", "y - goal_y [m]", "vx [m/s]", "vy [m/s]", "theta [rad]",
                 "v [m/s]", "omega [rad/s]"],
}
ACTION_MEANING = {
    "holonomic": "desired velocity (vx, vy) [m/s], map frame; then |dv| <= robot_max_accel * "
                 "time_step and |v| <= robot_max_speed",
    "unicycle": "(dv [m/s], dtheta [rad]) per time_step, clipped to +-unicycle_max_dv, "
                "+-unicycle_max_dtheta; v = clip(v + dv, +-robot_max_speed), omega = dtheta / "
                "time_step",
}


GRID_FRAME = {
    False: "robot-centred, map-axis-aligned, oldest frame first, row index along +y, column "
           "index along +x; frame k centred on the robot at its own time",
    True: "robot-centred, heading-aligned, oldest frame first, row index along the robot's +y, "
          "column index along its +x; frame k centred on the robot and in its heading at its own "
          "time (not turned since)",
}


class ModelFileError(RuntimeError):
    """A policy file is missing, truncated, does not match its sha256 or has bad metadata."""


class ExportedPolicy(nn.Module):
    """Grid codes in, the on-robot policy step out (see the module docstring)."""

    def __init__(self, on_robot: nn.Module):
        super().__init__()
        self.policy = on_robot

    def forward(self, grid: torch.Tensor, state: torch.Tensor,
                hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = grid.to(torch.float32) * 0.5
        return self.policy(x, state, hidden)


class ExportedPriorPolicy(nn.Module):
    """``ExportedPolicy`` of a policy that corrects obs-orca: obs-orca's action as a fourth input."""

    def __init__(self, on_robot: nn.Module):
        super().__init__()
        self.policy = on_robot

    def forward(self, grid: torch.Tensor, state: torch.Tensor, hidden: torch.Tensor,
                prior: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = grid.to(torch.float32) * 0.5
        return self.policy(x, state, hidden, prior)


PRIORS = ("obs-orca",)  # what the robot chain computes (observation_t.obs_orca_action)
SHIELDS = ("obs-orca",)  # what pas_driver applies to a command (ObsOrca::shield)
PRIOR_INPUT = {"dim": 2, "name": "prior", "source": "observation_t.obs_orca_action",
               "meaning": "obs-orca's action in this state, in the action's units (holonomic: "
                          "desired velocity (vx, vy) [m/s], map frame; unicycle: (dv [m/s], "
                          "dtheta [rad]) per time_step), without walls"}


# ---- metadata -----------------------------------------------------------------------------------


def build_metadata(cfg: Config, rnn_hidden: int, source: str = "") -> dict:
    env, s = cfg.env, cfg.env.scenario
    kin = s.kinematics
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "method": cfg.method,
        "kinematics": kin,
        "grid": {
            "frames": env.obs_frames, "rows": env.grid.size, "cols": env.grid.size,
            "resolution": env.grid.resolution, "fov_radius": env.grid.fov_radius,
            "heading_aligned": env.grid.heading_aligned, "dtype": "uint8",
            "codes": "0 free, 1 unknown, 2 occupied (value = code / 2)",
            "frame": GRID_FRAME[env.grid.heading_aligned],
        },
        "state": {"dim": len(STATE_LAYOUT[kin]), "layout": STATE_LAYOUT[kin], "frame": "map"},
        "hidden": {"dim": int(rnn_hidden), "reset": "zeros at the start of every episode"},
        "action": {"dim": 2, "meaning": ACTION_MEANING[kin]},
        "limits": {
            "time_step": s.time_step, "robot_max_speed": s.robot_max_speed,
            "robot_max_accel": s.robot_max_accel, "unicycle_max_dv": s.unicycle_max_dv,
            "unicycle_max_dtheta": s.unicycle_max_dtheta, "robot_radius": s.robot_radius,
        },
        "laser": config_to_dict(env.laser),
        "config_hash": config_hash(cfg),
        "config": config_to_dict(cfg),
        "source_checkpoint": str(source),
        "torch_version": torch.__version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if cfg.model.prior:  # absent otherwise: the files of policies without one stay as they were
        meta["prior"] = cfg.model.prior
        meta["prior_input"] = dict(PRIOR_INPUT)
    if cfg.model.shield:  # absent otherwise, as the prior
        meta["shield"] = cfg.model.shield
    return meta


def read_metadata(path: str | Path) -> dict:
    """metadata.json of a TorchScript archive, read with zipfile (no code runs)."""
    try:
        with zipfile.ZipFile(path) as z:
            names = [n for n in z.namelist() if n.endswith("/extra/" + METADATA_NAME)]
            if len(names) != 1:
                raise ModelFileError(f"{path}: no {METADATA_NAME} in the archive (not exported "
                                     f"by pas.export?)")
            return json.loads(z.read(names[0]).decode())
    except (zipfile.BadZipFile, OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ModelFileError(f"{path}: not a readable TorchScript archive ({e})") from None


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verify_model_file(path: str | Path) -> tuple[str, dict]:
    """Checks ``path`` against ``path.sha256`` and its metadata; returns (sha256, metadata).

    Raises ``ModelFileError`` with a one-line reason. Call before ``torch.jit.load``.
    """
    path = Path(path)
    side = path.with_name(path.name + ".sha256")
    if not path.is_file():
        raise ModelFileError(f"{path}: no such file")
    if not side.is_file():
        raise ModelFileError(f"{side}: missing; refusing to load an unverified model")
    try:
        expected = side.read_text().split()[0].strip().lower()
    except (OSError, IndexError, UnicodeDecodeError):
        raise ModelFileError(f"{side}: unreadable") from None
    if len(expected) != 64 or any(c not in "0123456789abcdef" for c in expected):
        raise ModelFileError(f"{side}: not a sha256 digest")
    actual = sha256_file(path)
    if actual != expected:
        raise ModelFileError(f"{path}: sha256 {actual[:12]}... does not match {side.name} "
                             f"({expected[:12]}...): truncated or modified file, refusing it")
    meta = read_metadata(path)
    check_metadata(meta, str(path))
    return actual, meta


def check_metadata(meta: dict, where: str = "model") -> None:
    try:
        if meta["format"] != FORMAT or int(meta["format_version"]) != FORMAT_VERSION:
            raise ModelFileError(f"{where}: format {meta.get('format')} v"
                                 f"{meta.get('format_version')}, expected {FORMAT} "
                                 f"v{FORMAT_VERSION}")
        if meta["kinematics"] not in STATE_LAYOUT:
            raise ModelFileError(f"{where}: kinematics {meta['kinematics']!r}")
        g = meta["grid"]
        if not (1 <= int(g["frames"]) <= 64 and 8 <= int(g["rows"]) <= 1024
                and 8 <= int(g["cols"]) <= 1024 and float(g["resolution"]) > 0):
            raise ModelFileError(f"{where}: grid {g}")
        if int(meta["state"]["dim"]) != len(STATE_LAYOUT[meta["kinematics"]]):
            raise ModelFileError(f"{where}: state dim {meta['state']['dim']} does not fit "
                                 f"{meta['kinematics']}")
        if int(meta["hidden"]["dim"]) < 1:
            raise ModelFileError(f"{where}: hidden dim {meta['hidden']['dim']}")
        if meta.get("prior") is not None and meta["prior"] not in PRIORS:
            raise ModelFileError(f"{where}: prior {meta['prior']!r}: the robot chain computes "
                                 f"{', '.join(PRIORS)} only")
        if meta.get("shield") is not None and (meta["shield"] not in SHIELDS
                                               or meta["kinematics"] != "holonomic"):
            raise ModelFileError(f"{where}: shield {meta['shield']!r} with kinematics "
                                 f"{meta['kinematics']!r}: the robot chain has the "
                                 f"{', '.join(SHIELDS)} shield of a holonomic policy only")
        for k in ("time_step", "robot_max_speed", "robot_max_accel", "unicycle_max_dv",
                  "unicycle_max_dtheta"):
            if not float(meta["limits"][k]) > 0:
                raise ModelFileError(f"{where}: limits.{k} must be > 0")
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, ModelFileError):
            raise
        raise ModelFileError(f"{where}: incomplete metadata ({e!r})") from None


# ---- recording and parity -----------------------------------------------------------------------


def record_observations(cfg: Config, agent, steps: int = 60, seed: int = 1000) -> list[dict]:
    """Observations of one simulated robot driven by the eager agent (episode resets included),
    each with obs-orca's action in its state (``prior``, float32 (1, 2): what the driver sends
    with an observation, and what a policy that corrects obs-orca is given)."""
    from pas.sim.envs import CrowdVectorEnv

    env = CrowdVectorEnv(1, cfg.env, seed_base=seed)
    obs, _ = env.reset()
    hidden = agent.initial_state(1)
    start = np.ones(1, bool)
    orca = config_to_dict(cfg.robot_orca)
    with_prior = bool(cfg.model.prior)
    out = []
    for _ in range(steps):
        prior = env.orca_actions(False, orca)
        out.append({"grid": obs["grid"].copy(), "gt": obs["gt"].copy(),
                    "state": obs["state"].copy(), "start": start.copy(), "prior": prior})
        actions, hidden = agent.act(obs, hidden, start, deterministic=True,
                                    prior=prior if with_prior else None)
        obs, _, term, trunc, _ = env.step(actions)
        start = term | trunc
    env.close()
    return out


@torch.no_grad()
def parity_check(agent, scripted: torch.jit.ScriptModule, records: list[dict]) -> float:
    """max |action_eager - action_scripted| over `records`, each side with its own hidden."""
    h_eager = agent.initial_state(1)
    h_ts = torch.zeros(1, int(agent.model.rnn_hidden))
    worst = 0.0
    key = agent.input_key
    with_prior = bool(agent.model.prior)
    for r in records:
        a_eager, h_eager = agent.act(r, h_eager, r["start"], deterministic=True,
                                     prior=r["prior"] if with_prior else None)
        if r["start"][0]:
            h_ts = torch.zeros_like(h_ts)
        grid = torch.from_numpy(np.ascontiguousarray(r[key]))
        inputs = (grid, torch.from_numpy(r["state"]), h_ts)
        if with_prior:
            inputs += (torch.from_numpy(np.asarray(r["prior"], np.float32)),)
        a_ts, h_ts = scripted(*inputs)
        worst = max(worst, float(np.max(np.abs(a_eager - a_ts.numpy()))))
    return worst


# ---- export -------------------------------------------------------------------------------------


def script_module(agent) -> torch.jit.ScriptModule:
    wrap = ExportedPriorPolicy if agent.model.prior else ExportedPolicy
    wrapper = wrap(agent.on_robot_module()).eval()
    try:
        return torch.jit.script(wrapper)
    except Exception as e:  # noqa: BLE001 - fall back to tracing a fixed-shape graph
        print(f"pas.export: torch.jit.script failed ({e.__class__.__name__}); tracing",
              file=sys.stderr)
        cfg = agent.config
        g = cfg.env.grid.size
        sd = 7 if cfg.env.scenario.kinematics == "unicycle" else 4
        ex = (torch.zeros(1, cfg.env.obs_frames, g, g, dtype=torch.uint8), torch.zeros(1, sd),
              torch.zeros(1, int(agent.model.rnn_hidden)))
        if agent.model.prior:
            ex += (torch.zeros(1, 2),)
        return torch.jit.trace(wrapper, ex)


def export_policy(agent, out: str | Path, source: str = "", parity_steps: int = 60,
                  seed: int = 1000) -> dict:
    """Scripts `agent`, checks parity, writes `out` and `out`.sha256 atomically; returns metadata."""
    out = Path(out)
    cfg = agent.config
    if cfg.model.grid_input == "gt":
        raise ValueError(f"method {cfg.method} needs ground-truth grids, which a robot "
                         "does not have; export an observation-grid method")
    if cfg.model.prior and cfg.model.prior not in PRIORS:
        raise ValueError(f"model.prior {cfg.model.prior}: the robot chain computes "
                         f"{', '.join(PRIORS)} only")
    if cfg.model.shield and cfg.model.shield not in SHIELDS:
        raise ValueError(f"model.shield {cfg.model.shield}: the robot chain has "
                         f"{', '.join(SHIELDS)} only")
    uses = [f"corrects {cfg.model.prior}" if cfg.model.prior else "",
            f"acts inside the {cfg.model.shield} shield" if cfg.model.shield else ""]
    if any(uses) and cfg.env.has_walls():
        raise ValueError(f"this policy {' and '.join(u for u in uses if u)} and was trained "
                         f"with walls (env.scenario.layout {cfg.env.scenario.layout_text()}, "
                         f"{len(cfg.env.scenario.obstacles)} obstacles): the simulator's obs-orca "
                         "avoids the walls it sees, the driver's knows none (it has no "
                         "polygons), so the robot would act otherwise than training did; export "
                         "a policy trained in the open")
    scripted = script_module(agent)
    records = record_observations(agent.config, agent, parity_steps, seed)
    worst = parity_check(agent, scripted, records)
    if not worst <= PARITY_TOL:
        raise RuntimeError(f"parity failed: max |delta action| = {worst:.3g} > {PARITY_TOL}")
    meta = build_metadata(agent.config, int(agent.model.rnn_hidden), source)
    meta["parity"] = {"steps": len(records), "seed": seed, "max_abs_diff": worst,
                      "tolerance": PARITY_TOL}
    return _write(scripted, meta, out)


class GoalSeeker(nn.Module):
    """A scripted stand-in policy for bring-up: heads straight for the goal, ignores the grid.

    Same interface and action meaning as a learned policy, so the whole chain (driver, LCM,
    inference, limits, watchdog) can be checked with a predictable robot before a trained policy
    is trusted with it. The hidden state is passed through unchanged.
    """

    def __init__(self, unicycle: bool, max_speed: float, max_accel: float, gain: float = 1.0):
        super().__init__()
        self.unicycle = unicycle
        self.max_speed = max_speed
        self.brake = 0.5 * max_accel  # plan to stop with half the acceleration limit
        self.gain = gain

    def forward(self, grid: torch.Tensor, state: torch.Tensor,
                hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        d = -state[:, 0:2]  # robot -> goal
        dist = torch.linalg.vector_norm(d, dim=1, keepdim=True).clamp_min(1e-6)
        # Slow enough to stop at the goal: v <= sqrt(2 a d), and v <= gain * d near it.
        speed = torch.minimum(torch.clamp(self.gain * dist, max=self.max_speed),
                              torch.sqrt(2.0 * self.brake * dist))
        if not self.unicycle:
            return d / dist * speed, hidden
        err = torch.atan2(d[:, 1:2], d[:, 0:1]) - state[:, 4:5]
        err = torch.atan2(torch.sin(err), torch.cos(err))
        v_target = speed * torch.clamp(torch.cos(err), min=0.0)
        return torch.cat([v_target - state[:, 5:6], err], dim=1), hidden


def export_goal_seeker(cfg: Config, out: str | Path, hidden_dim: int = 8) -> dict:
    """Exports ``GoalSeeker`` for cfg's kinematics and limits, in the learned policies' format."""
    s = cfg.env.scenario
    uni = s.kinematics == "unicycle"
    accel = s.unicycle_max_dv / s.time_step if uni else s.robot_max_accel
    eager = ExportedPolicy(GoalSeeker(uni, s.robot_max_speed, accel)).eval()
    scripted = torch.jit.script(eager)
    g = cfg.env.grid.size
    sd = len(STATE_LAYOUT[s.kinematics])
    gen = torch.Generator().manual_seed(0)
    worst = 0.0
    with torch.no_grad():
        for _ in range(20):
            grid = torch.randint(0, 3, (1, cfg.env.obs_frames, g, g), dtype=torch.uint8,
                                 generator=gen)
            st = torch.randn(1, sd, generator=gen) * 3
            h = torch.randn(1, hidden_dim, generator=gen)
            a0, _ = eager(grid, st, h)
            a1, _ = scripted(grid, st, h)
            worst = max(worst, float((a0 - a1).abs().max()))
    meta = build_metadata(cfg, hidden_dim, source="goal-seeker")
    meta["method"] = "goal-seeker"
    meta["parity"] = {"steps": 20, "seed": 0, "max_abs_diff": worst, "tolerance": PARITY_TOL}
    return _write(scripted, meta, Path(out))


def _write(scripted, meta: dict, out: Path) -> dict:
    buf = io.BytesIO()
    torch.jit.save(scripted, buf, _extra_files={METADATA_NAME: json.dumps(meta, indent=1)})
    data = buf.getvalue()
    with zipfile.ZipFile(io.BytesIO(data)) as z:  # pas_driver reads it without inflating
        info = [i for i in z.infolist() if i.filename.endswith("/extra/" + METADATA_NAME)]
        if len(info) != 1 or info[0].compress_type != zipfile.ZIP_STORED:
            raise RuntimeError(f"torch.jit.save did not store {METADATA_NAME} uncompressed")
    digest = hashlib.sha256(data).hexdigest()
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out, data)
    atomic_write_bytes(out.with_name(out.name + ".sha256"), f"{digest}  {out.name}\n".encode())
    meta["sha256"] = digest
    return meta


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pas.export", description=__doc__.split("\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkpoint", help="run folder (config.yaml + best.pt)")
    src.add_argument("--goal-seeker", action="store_true",
                     help="export the scripted head-for-the-goal bring-up policy instead")
    ap.add_argument("--config", action="append", default=[],
                    help="with --goal-seeker: YAML overrides (kinematics, limits, grid)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="with --goal-seeker: key.path=value overrides")
    ap.add_argument("--out", required=True, help="TorchScript file to write, e.g. policy.ts")
    ap.add_argument("--parity-steps", type=int, default=60,
                    help="recorded simulator observations for the parity check")
    ap.add_argument("--seed", type=int, default=1000, help="first episode seed of the recording")
    args = ap.parse_args(argv)
    torch.manual_seed(0)
    try:
        if args.goal_seeker:
            from pas.config import load_config

            meta = export_goal_seeker(load_config(args.config, args.set), args.out)
        else:
            from pas.learn.agent import load_agent

            agent = load_agent(args.checkpoint, device="cpu")
            meta = export_policy(agent, args.out, source=args.checkpoint,
                                 parity_steps=args.parity_steps, seed=args.seed)
    except (OSError, ValueError, RuntimeError) as e:
        print(f"pas.export: {e}", file=sys.stderr)
        return 1
    g = meta["grid"]
    print(f"pas.export: wrote {args.out} ({meta['method']}, {meta['kinematics']}, grid "
          f"{g['frames']}x{g['rows']}x{g['cols']}, parity {meta['parity']['max_abs_diff']:.2e} "
          f"over {meta['parity']['steps']} steps, sha256 {meta['sha256'][:16]}...)")
    return 0
