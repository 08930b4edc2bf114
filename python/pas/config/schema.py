"""The typed schema: every default of env, robot ORCA, models, PPO, pre-training, evaluation.

Each field carries its documentation and valid range (``_f``); ``docs/configuration.md`` is
generated from these (``python -m pas.config --markdown``). The compiled core reads the ``env``
part; ``tests/test_env_params.py`` checks that its defaults and ranges agree with the ones here.
"""

from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass, field

from pas.util import PasError

SCHEMA_VERSION = 2


class ConfigError(PasError, ValueError):
    """A configuration value or file is invalid; the message names the file and key path."""


def _f(default, doc: str, *, lo=None, hi=None, lo_open=False, choices=None, ranged=False,
       polygons=False, mix=False):
    """A dataclass field with its documentation and valid range. A ``ranged`` field takes a
    value or a per-episode range ``[lo, hi]`` (kept as a tuple; see RANGED_FIELDS); a
    ``polygons`` field a list of polygons, each a list of ``[x, y]`` vertices; a ``mix`` field
    one of its choices or a mapping of the mixable ones to probabilities per episode (see
    MIXABLE_LAYOUTS)."""
    meta = {"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices,
            "ranged": ranged, "polygons": polygons, "mix": mix}
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda: tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


# ---- environment --------------------------------------------------------------------------------


@dataclass
class ScenarioConfig:
    """The circle-crossing scenario (SPEC section 2). Lengths in m, times in s, angles in rad."""

    time_step: float = _f(0.25, "simulation and control period [s]", lo=0, lo_open=True)
    max_steps: int = _f(200, "episode limit in steps (50 s); reaching it truncates", lo=1,
                        hi=1_000_000)
    num_humans: int = _f(6, "humans in the crowd, or a range [lo, hi]: each episode draws its "
                         "crowd size uniformly from lo..hi (buffers take hi)", lo=0, hi=1000,
                         ranged=True)
    robot_visible: float = _f(0.0, "probability per episode that the humans see the robot: it "
                              "is then an agent of their ORCA (CrowdNav's robot.visible) at its "
                              "position with its velocity of the step before", lo=0, hi=1)
    human_radius_min: float = _f(0.3, "human radius ~ U[min, max) [m]", lo=0, lo_open=True)
    human_radius_max: float = _f(0.4, "see human_radius_min [m]", lo=0, lo_open=True)
    human_speed_min: float = _f(0.5, "human preferred speed ~ U[min, max) [m/s]", lo=0)
    human_speed_max: float = _f(1.5, "see human_speed_min [m/s]", lo=0)
    circle_radius: float = _f(4.0, "radius of the human start/goal circle [m]", lo=0, lo_open=True)
    spawn_noise: float = _f(1.0, "start/goal noise ~ U[-n, n)^2 [m]", lo=0)
    spawn_gap: float = _f(0.25, "extra clearance between spawns and goals [m]", lo=0)
    orca_neighbor_dist: float = _f(10.0, "human ORCA neighbour distance [m]", lo=0)
    orca_time_horizon: float = _f(5.0, "human ORCA time horizon [s]", lo=0, lo_open=True)
    orca_time_horizon_obst: float = _f(5.0, "human ORCA obstacle horizon [s]", lo=0, lo_open=True)
    orca_radius_pad: float = _f(0.01, "ORCA radius = radius + pad + safety space [m]", lo=0)
    orca_safety_space: float = _f(0.15, "human ORCA safety space [m]", lo=0)
    kinematics: str = _f("holonomic", "robot kinematics", choices=("holonomic", "unicycle"))
    robot_radius: float = _f(0.3, "robot radius [m]", lo=0, lo_open=True)
    robot_max_speed: float = _f(2.0, "robot speed limit [m/s]", lo=0, lo_open=True)
    robot_max_accel: float = _f(1.0, "holonomic acceleration limit [m/s^2]", lo=0, lo_open=True)
    unicycle_max_dv: float = _f(0.1, "unicycle |dv| per step [m/s]", lo=0, lo_open=True)
    unicycle_max_dtheta: float = _f(0.25, "unicycle |dtheta| per step [rad]", lo=0, lo_open=True)
    start_half_width: float = _f(5.0, "robot start ~ U[-w, w)^2 [m]", lo=0, lo_open=True)
    min_start_goal_dist: float = _f(6.0, "minimum robot start-goal distance [m]", lo=0)
    success_reward: float = _f(10.0, "reward on reaching the goal")
    collision_penalty: float = _f(-5.0, "reward on collision")
    discomfort_dist: float = _f(0.25, "surface gap below which the robot is too close [m]", lo=0)
    discomfort_penalty_factor: float = _f(10.0, "discomfort reward = factor * dt * (d_min - dist)")
    progress_factor: float = _f(2.0, "progress reward = factor * (d_goal(t-1) - d_goal(t))")
    spin_penalty: float = _f(0.0, "unicycle: reward -= spin_penalty * dtheta^2", lo=0)
    back_penalty: float = _f(0.0, "unicycle: reward -= back_penalty * |v| when v < 0", lo=0)
    layout: str = _f("open", "the scene (docs/walls.md): open (the circle crossing; walls only "
                     "from obstacles), corridor (the robot walks along a hallway closed at both "
                     "ends, people walk it both ways keeping to their right) or corner (an L "
                     "junction closed at both ends, the robot and its goal in different arms, "
                     "people coming round the corner); or a mix of the wall layouts drawn per "
                     "episode, a mapping {layout: probability} summing to 1, e.g. {corridor: "
                     "0.5, corner: 0.5} (each layout's keys keep their meaning; a name given on "
                     "top replaces the mix)", choices=("open", "corridor", "corner"), mix=True)
    corridor_width: float = _f(3.0, "corridor: free width between the walls [m], or a range "
                               "[lo, hi] drawn per episode; > 2 (max(robot_radius, "
                               "human_radius_max) + spawn_gap)", lo=0, lo_open=True, ranged=True)
    corridor_length: float = _f(12.0, "corridor: length [m] (closed ends), or a range", lo=6,
                                ranged=True)
    corner_arm_width: float = _f(2.5, "corner: free width of both arms [m], or a range; > 2 "
                                 "(max(robot_radius, human_radius_max) + spawn_gap)", lo=0,
                                 lo_open=True, ranged=True)
    corner_arm_length: float = _f(6.0, "corner: length of each arm beyond the junction [m], or "
                                  "a range", lo=3, ranged=True)
    wall_thickness: float = _f(0.2, "thickness of the layouts' walls [m]", lo=0, lo_open=True)
    layout_angle: float = _f(0.0, "rotation of the whole scene about the robot's goal [rad], or "
                             "a range drawn per episode, e.g. [0, 6.283185307179586]", lo=0,
                             hi=2 * math.pi, ranged=True)
    layout_mirror: float = _f(0.0, "probability per episode that the scene is mirrored (the "
                              "corner turns right instead of left)", lo=0, hi=1)
    obstacles: tuple = _f((), "static obstacles of the user's: polygons [[x, y], ...] with at "
                          "least 3 vertices, counter-clockwise, not self-intersecting, in the "
                          "layout's frame (open: the world frame, goal at the origin); added to "
                          "the layout's walls; a robot goal or start inside them, or a goal the "
                          "start cannot reach at the robot's radius, is refused", polygons=True)

    def layouts(self) -> dict:
        """The layouts the episodes are drawn from, with their probabilities ({layout: 1.0}
        without a mix), in the schema's order of the choices."""
        return dict(self.layout) if isinstance(self.layout, dict) else {self.layout: 1.0}

    def layout_text(self) -> str:
        """The layout as a message names it: corner, or corridor 0.5 + corner 0.5 (a mix)."""
        mix = self.layouts()
        if len(mix) == 1:
            return next(iter(mix))
        return " + ".join(f"{name} {p:g}" for name, p in mix.items())


@dataclass
class LaserConfig:
    """The simulated 2D laser (RPLIDAR A3-like), REP-117 conventions."""

    num_beams: int = _f(1440, "beams per scan", lo=1, hi=1 << 20)
    fov: float = _f(2 * math.pi, "angular field of view [rad]", lo=0, hi=2 * math.pi + 1e-9,
                    lo_open=True)
    range_min: float = _f(0.0, "shorter returns are invalid [m]", lo=0)
    range_max: float = _f(25.0, "no return beyond this [m]", lo=0, lo_open=True)


@dataclass
class GridConfig:
    """Robot-centred occupancy grids (SPEC section 3)."""

    size: int = _f(100, "cells per side", lo=8, hi=1024)
    resolution: float = _f(0.1, "cell edge [m]", lo=0, lo_open=True)
    fov_radius: float = _f(3.0, "visible range of the observation grid [m]", lo=0)
    heading_aligned: bool = _f(False, "rotate the grids with the robot heading (paper: false)")


@dataclass
class DetectorConfig:
    """Faults of the simulated person detector (docs/evaluation.md, "Detector faults").

    Each takes a value or a per-episode range ``[lo, hi]`` (each episode draws its level
    uniformly; the latency as an integer). They change only what the robot observes (the detections in O_t and the humans obs-orca
    avoids), never G_t, rewards or collisions; all zero (the default) is a perfect detector and
    the episodes of before. Faults need ``grid_source: scan``.
    """

    miss_prob: float = _f(0.0, "probability that a visible human is not detected in a scan",
                          lo=0, hi=1, ranged=True)
    false_positives: float = _f(0.0, "mean phantom persons per scan (Poisson), uniform by area "
                                "in the field of view within the grid's visible range", lo=0,
                                hi=20, ranged=True)
    position_noise: float = _f(0.0, "sd of the Gaussian noise on each detected position, per "
                               "axis [m]", lo=0, ranged=True)
    latency_steps: int = _f(0, "scans between a detection and its use; the first k steps of an "
                            "episode see no detections", lo=0, hi=20, ranged=True)


@dataclass
class TrackerConfig:
    """The model-based robot's person tracker: the velocities of the detected people that
    obs-orca and the prior of ``model.prior`` avoid (cpp/include/pas/tracker.h). The defaults are
    the paper's obs-orca: each velocity the displacement since the step before, zero after a gap.
    """

    alpha: float = _f(1.0, "position gain of the alpha-beta filter on each person's detections "
                      "(beta = alpha^2 / (2 - alpha)); 1 = finite differences (paper)", lo=0,
                      hi=1, lo_open=True)
    max_gap: int = _f(1, "longest gap [steps] between two detections of a person that keeps its "
                      "track (and velocity); 1 = none (paper)", lo=1, hi=20)


@dataclass
class EnvConfig:
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    laser: LaserConfig = field(default_factory=LaserConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    grid_source: str = _f("scan", "how O_t is built: laser ray casting or exact analytic shadows",
                          choices=("scan", "analytic"))
    obs_frames: int = _f(4, "T_O: stacked observation grids, oldest first", lo=1, hi=64)
    gt_frames: int = _f(1, "stacked ground-truth grids (4 for the Seq-GT methods)", lo=1, hi=64)
    grid_dtype: str = _f("uint8", "grid buffers: uint8 codes (value*2) or float16 values",
                         choices=("uint8", "float16"))
    num_threads: int = _f(1, "C++ worker threads stepping the batch", lo=1, hi=256)

    def core_params(self) -> dict:
        """The nested dict the compiled core takes: every field but PYTHON_ONLY_ENV_FIELDS, a
        ranged field X as X (its value or the range's lower end) and X_max (the upper end, -1
        for a single value)."""
        d = config_to_dict(self)
        for name in PYTHON_ONLY_ENV_FIELDS:
            d.pop(name)
        for section, name in RANGED_FIELDS:
            value = d[section][name]
            lo, hi = value if isinstance(value, list) else (value, type(value)(-1))
            d[section][name], d[section][f"{name}_max"] = lo, hi
        # A mix of the two wall layouts: the first, and the probability of the other
        # (the core's layout_mix; layouts() keeps the schema's order).
        mix = list(self.scenario.layouts().items())
        d["scenario"]["layout"] = mix[0][0]
        d["scenario"]["layout_mix"] = mix[1][1] if len(mix) > 1 else 0.0
        return d

    def max_humans(self) -> int:
        """The largest crowd of any episode."""
        n = self.scenario.num_humans
        return max(n) if isinstance(n, tuple) else n

    def randomized(self) -> bool:
        """Whether episodes differ in crowd size, robot visibility or detector fault levels."""
        return (self.scenario.robot_visible > 0 or any(
            isinstance(getattr(getattr(self, sec), name), tuple) for sec, name in RANGED_FIELDS
            if (sec, name) not in LAYOUT_RANGED_FIELDS))

    def has_walls(self) -> bool:
        """Whether the scene has static obstacles (a layout with walls or obstacles given)."""
        return self.scenario.layouts() != {"open": 1.0} or bool(self.scenario.obstacles)


# The layouts that a mix (env.scenario.layout as a mapping) draws between: the wall layouts. The
# open circle crossing is drawn without the layout's stream, from keys of its own, and the core's
# mix is one probability, that of the other wall layout (layout_mix).
MIXABLE_LAYOUTS = ("corridor", "corner")
# EnvConfig fields that stay in Python (buffer dtype, thread count); the core reads all others.
PYTHON_ONLY_ENV_FIELDS = ("grid_dtype", "num_threads")
# (section, field) of the env fields that take a per-episode range (the core's X and X_max).
LAYOUT_RANGED_FIELDS = (("scenario", "corridor_width"), ("scenario", "corridor_length"),
                        ("scenario", "corner_arm_width"), ("scenario", "corner_arm_length"),
                        ("scenario", "layout_angle"))
RANGED_FIELDS = (("scenario", "num_humans"), ("detector", "miss_prob"),
                 ("detector", "false_positives"), ("detector", "position_noise"),
                 ("detector", "latency_steps")) + LAYOUT_RANGED_FIELDS


@dataclass
class RobotOrcaConfig:
    """The model-based robot (gt-orca, obs-orca and pre-training data collection).

    Defaults: the humans' own ORCA settings (10 m, 5 s, 5 s, safety space 0.15 m), so the robot
    avoids the way the crowd does; preferred speed = the robot's speed limit (2 m/s), the
    fastest honest baseline. See docs/decisions.md.
    """

    neighbor_dist: float = _f(10.0, "neighbour distance [m]", lo=0)
    max_neighbors: int = _f(10, "most humans considered", lo=0)
    time_horizon: float = _f(5.0, "time horizon [s]", lo=0, lo_open=True)
    time_horizon_obst: float = _f(5.0, "obstacle time horizon [s]", lo=0, lo_open=True)
    safety_space: float = _f(0.15, "added to every radius in the robot's ORCA [m]", lo=0)
    pref_speed: float = _f(2.0, "preferred speed towards the goal [m/s]", lo=0)
    responsibility: float = _f(0.5, "the robot's share of each person's avoidance, in [0, 1]: "
                               "0.5 as RVO2 (people avoid it too), 1 for people blind to it",
                               lo=0, hi=1)


# ---- learning -----------------------------------------------------------------------------------

METHODS = ("gt-orca", "obs-orca", "obs-fe", "gt-fe", "seq-obs-fe", "seq-gt-fe", "pas-vae",
           "seq-gt-vae")


@dataclass
class ModelConfig:
    """Networks of SPEC section 4 (upstream sizes)."""

    encoder: str = _f("vae", "grid encoder: PaS VAE encoder or plain CNN", choices=("vae", "cnn"))
    grid_input: str = _f("obs", "grids fed to the encoder: observation O_t or ground truth G_t",
                         choices=("obs", "gt"))
    sequence: bool = _f(True, "feed the 4-frame stack (true) or the current frame only")
    channels: tuple = _f((32, 64, 128, 64, 32), "conv channels of the 5 encoder blocks")
    latent_dim: int = _f(128, "latent / feature size", lo=1)
    state_embed: int = _f(16, "robot-state embedding size", lo=1)
    rnn_input: int = _f(64, "size of the layer before the GRU", lo=1)
    rnn_hidden: int = _f(128, "GRU hidden size", lo=1)
    actor_hidden: int = _f(128, "actor MLP width", lo=1)
    critic_hidden: tuple = _f((128, 32), "critic MLP widths")
    action_dist: str = _f("gaussian", "the action distribution: gaussian (upstream: N(mean, std) on "
                          "the env's action, which the env clips to the robot's limits) or "
                          "squashed (N on u, applied inside the limits as tanh of u times each "
                          "limit, holonomic as the velocity change inside the acceleration disk, "
                          "with the exact log-probability of the applied action) or command "
                          "(squashed onto the velocity command, as cmd_vel: the unicycle's "
                          "target speed within +-robot_max_speed and its turn, the holonomic "
                          "velocity within the speed disk; the step is then clipped to the "
                          "acceleration limit, models/actions.py)",
                          choices=("gaussian", "squashed", "command"))
    state_frame: str = _f("world", "the robot state the policy reads: world (as the env gives it: "
                          "goal offset and velocity in the world frame, the raw heading) or robot "
                          "(unicycle: both rotated into the robot's frame, the heading as cos "
                          "and sin; inside the model, the driver is unchanged)",
                          choices=("world", "robot"))
    rl_features: bool = _f(False, "the policy also reads the same grids through a CNN of its own "
                           "(the FE methods' encoder) that only the RL losses train, beside the "
                           "VAE latent; with ppo.rl_trains_encoder false the latent stays the "
                           "PaS estimate's and the CNN carries what the RL needs (VAE encoders)")
    prior: str = _f("", "a model-based robot the policy corrects (ours): obs-orca = the action "
                    "mean is obs-orca's action in the same state (its preimage under the squash) "
                    "plus the network's output, which starts at 0, so the untrained mean policy "
                    "is obs-orca; on the robot the driver computes obs-orca's action (without "
                    "walls: one trained with walls is not exported; docs/deployment.md); '' = "
                    "none (paper). models/policy.py", choices=("", "obs-orca"))
    shield: str = _f("", "a model-based safety layer between the policy and the robot (ours): "
                     "obs-orca = the policy's action (a holonomic velocity) is the preferred "
                     "velocity of one obs-orca ORCA step, and the robot is sent the velocity "
                     "ORCA chooses among the people it detects and the walls it sees (the same "
                     "inputs as obs-orca, cfg.robot_orca); part of the env's dynamics for PPO "
                     "(the policy's own sample is what it learns from); holonomic robots only; "
                     "'' = none (paper). sim/orca_policy.py", choices=("", "obs-orca"))


@dataclass
class PPOConfig:
    """Recurrent PPO (upstream values). Advantages are normalised over the rollout and a
    timeout (a truncation) is bootstrapped from V(final observation) (SPEC section 4)."""

    num_envs: int = _f(12, "parallel envs", lo=1)
    num_steps: int = _f(30, "rollout length per env and update", lo=1)
    update_epochs: int = _f(5, "PPO epochs per update", lo=1)
    num_minibatches: int = _f(2, "minibatches of sequences per epoch", lo=1)
    seq_len: int = _f(0, "steps per training sequence: each env's rollout is cut into "
                      "num_steps / seq_len sequences, each re-run from the GRU state stored "
                      "before its first step (back-propagation through seq_len steps); "
                      "0 = the whole rollout (upstream)", lo=0)
    clip_coef: float = _f(0.2, "PPO ratio clip (also on the value)", lo=0)
    clip_vloss: bool = _f(True, "clip the value loss")
    vf_coef: float = _f(0.5, "value loss weight", lo=0)
    ent_coef: float = _f(0.0, "entropy bonus weight", lo=0)
    gamma: float = _f(0.99, "discount", lo=0, hi=1)
    gae_lambda: float = _f(0.95, "GAE lambda", lo=0, hi=1)
    learning_rate: float = _f(1e-5, "Adam learning rate", lo=0, lo_open=True)
    adam_eps: float = _f(1e-5, "Adam epsilon", lo=0, lo_open=True)
    max_grad_norm: float = _f(0.5, "gradient clip (global norm)", lo=0, lo_open=True)
    total_steps: int = _f(15_000_000, "env steps to train for", lo=1)
    pas_coef: float = _f(1.0 / 180.0, "weight of the PaS loss ||z_G - z_O||^2 (element mean); "
                         "1/180 matches upstream's mean-then-divide-by-batch", lo=0)
    kl_coef: float = _f(0.00025, "weight of the PaS encoder's KL term", lo=0)
    est_coef: float = _f(0.0, "weight of the estimation loss ||G_t - decode(z_O)||^2", lo=0)
    rl_trains_encoder: bool = _f(True, "the RL losses' gradient reaches the VAE encoder (paper); "
                                 "false: only the PaS, KL and estimation losses train it and the "
                                 "policy learns on its latent as given")
    encoder_epochs: int = _f(0, "PPO epochs per update that re-run the grid encoder, so the RL "
                             "and auxiliary losses train it; the other epochs reuse the latents "
                             "drawn while acting (encoder untouched, ~4x cheaper on CPU); "
                             "0 = every epoch (paper)", lo=0)
    norm_refresh_stride: int = _f(1, "the encoder's BatchNorm statistics are refreshed after "
                                  "each update from every k-th rollout step of every env "
                                  "(1 = the whole rollout)", lo=1)
    gt_vae: str = _f("", "GT-VAE checkpoint file (required by the vae encoder); relative paths "
                     "are looked up beside the run's config.yaml first, then from the cwd")
    anneal_lr: bool = _f(False, "decay the learning rate linearly to 0 over total_steps "
                         "(upstream: constant)")
    anneal_knee_frac: float = _f(1.0, "with anneal_lr: the decay is piecewise linear, from "
                                 "learning_rate to anneal_knee_lr at this fraction of the "
                                 "updates, then to 0 at the last (ours; 1 = one straight line "
                                 "to 0)", lo=0, lo_open=True, hi=1)
    anneal_knee_lr: float = _f(0.0, "learning rate at the knee of anneal_knee_frac", lo=0)
    imitation: str = _f("", "a teacher whose actions the policy is also trained to take, in "
                        "the states its own rollouts visit (ours): obs-orca or gt-orca; '' = "
                        "none (paper). The loss is the squared distance between the action of "
                        "the policy's mean and the teacher's, as fractions of each range",
                        choices=("", "obs-orca", "gt-orca"))
    imitation_coef: float = _f(1.0, "with imitation: the weight of its loss at the start; it "
                               "decays linearly to 0 at imitation_frac of the updates", lo=0)
    imitation_frac: float = _f(0.5, "with imitation: the fraction of the updates after which "
                               "the policy learns from its reward alone", lo=0, lo_open=True,
                               hi=1)


@dataclass
class PretrainConfig:
    """GT-VAE pre-training (upstream schedule)."""

    train_episodes: int = _f(1000, "ORCA-driven episodes for training", lo=1)
    val_episodes: int = _f(100, "episodes for validation", lo=1)
    test_episodes: int = _f(200, "episodes for testing", lo=1)
    train_seed_base: int = _f(100_000, "first seed of the training episodes", lo=0)
    val_seed_base: int = _f(200_000, "first seed of the validation episodes", lo=0)
    test_seed_base: int = _f(300_000, "first seed of the test episodes", lo=0)
    epochs: int = _f(300, "passes over the training frames (at most, with patience)", lo=1)
    patience: int = _f(0, "stop after this many epochs in a row whose validation loss is not "
                       "min_delta below the best (a flat validation loss); 0 = run every epoch",
                       lo=0)
    min_delta: float = _f(0.002, "with patience: the relative improvement of the validation "
                          "loss that counts (0.002 = 0.2%)", lo=0)
    batch_size: int = _f(16, "minibatch size", lo=1)
    learning_rate: float = _f(1e-3, "Adam learning rate", lo=0, lo_open=True)
    weight_decay: float = _f(1e-5, "Adam weight decay", lo=0)
    kl_coef: float = _f(0.00025, "weight of the KL term of the ELBO", lo=0)
    driver: str = _f("gt-orca", "robot policy driving the collection episodes",
                     choices=("gt-orca", "obs-orca"))
    init: str = _f("", "start from this GT-VAE (a gt_vae.pt of the same channels, latent and "
                   "grid) instead of random weights: fine-tuning on this config's crowd; "
                   "empty: random weights")


@dataclass
class EvalConfig:
    episodes: int = _f(500, "test episodes (seeds seed_base ...)", lo=1)
    seed_base: int = _f(1000, "first test seed", lo=0)
    num_envs: int = _f(50, "envs stepped together", lo=1)
    val_episodes: int = _f(100, "validation episodes during training", lo=1)
    val_seed_base: int = _f(0, "first validation seed", lo=0)
    is_thresholds: tuple = _f((0.4, 0.6), "decoded estimate: <= lo free, >= hi occupied")


@dataclass
class TrainConfig:
    seed: int = _f(0, "torch / numpy seed", lo=0)
    train_seed_base: int = _f(2000, "first training episode seed", lo=0)
    device: str = _f("auto", "auto (CUDA when present), cpu or cuda", choices=("auto", "cpu", "cuda"))
    torch_threads: int = _f(0, "torch intra-op threads; 0 = as many as the machine has", lo=0)
    log_interval: int = _f(10, "updates between log lines", lo=1)
    val_interval: int = _f(400, "updates between validations and checkpoints", lo=1)
    checkpoint_interval: int = _f(100, "updates between resumable checkpoints", lo=1)
    async_collect: bool = _f(False, "collect the next rollout in an actor thread while the "
                             "learner updates on the last one (both cores in one run, one torch "
                             "thread per side; policy lag of one update, resume stays exact)")
    keep_top: int = _f(0, "also keep the weights of the k best validations (ties: the later) "
                       "in top/, the candidates that python -m pas.select re-validates on more "
                       "episodes; 0 = best.pt only", lo=0)


# Options retired in schema version 2 (experiments never adopted), with the value at which each
# did nothing. A file may still hold one at that value (every resolved config.yaml written
# before version 2 does): the loader drops it. Any other value is refused with this message.
RETIRED = {
    "model.init_log_std": 0.0,
    "model.privileged_critic": False,
    "ppo.norm_adv": True,
    "ppo.target_kl": 0.0,
    "ppo.refresh_latents": False,
    "ppo.teacher": "none",
    "ppo.teacher_coef": 0.0,
    "ppo.teacher_decay_steps": 0,
    "ppo.bootstrap_timeouts": True,
    "ppo.time_penalty": 0.0,
    "ppo.log_std_schedule": "learned",
    "ppo.final_log_std": -1.2,
    "ppo.encoder_init": "",
    "ppo.freeze_encoder": False,
    "ppo.norm_reward": False,
    "train.max_nonfinite": 10,
    "train.ema_decay": 0.0,
}

@dataclass
class Config:
    """Everything one run needs. ``method`` picks the row of the paper's table."""

    method: str = _f("pas-vae", "method", choices=METHODS)
    env: EnvConfig = field(default_factory=EnvConfig)
    robot_orca: RobotOrcaConfig = field(default_factory=RobotOrcaConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def env_params(self) -> dict:
        """The nested dict the compiled core takes (everything but Python-side knobs)."""
        return self.env.core_params()

def _plain(v):
    """Tuples, nested ones too, as lists (what YAML and JSON write); a mapping as a copy."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return [_plain(x) for x in v] if isinstance(v, (tuple, list)) else v


def config_to_dict(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = config_to_dict(v)
        else:
            out[f.name] = _plain(v)
    return out
