# resolved configuration (pas)
schema_version: 2
method: obs-fe
env:
  scenario:
    time_step: 0.25
    max_steps: 200
    num_humans: 6
    robot_visible: 0.0
    human_radius_min: 0.3
    human_radius_max: 0.4
    human_speed_min: 0.5
    human_speed_max: 1.5
    circle_radius: 4.0
    spawn_noise: 1.0
    spawn_gap: 0.25
    orca_neighbor_dist: 10.0
    orca_time_horizon: 5.0
    orca_time_horizon_obst: 5.0
    orca_radius_pad: 0.01
    orca_safety_space: 0.15
    kinematics: holonomic
    robot_radius: 0.3
    robot_max_speed: 2.0
    robot_max_accel: 1.0
    unicycle_max_dv: 0.1
    unicycle_max_dtheta: 0.25
    start_half_width: 5.0
    min_start_goal_dist: 6.0
    success_reward: 10.0
    collision_penalty: -5.0
    discomfort_dist: 0.25
    discomfort_penalty_factor: 10.0
    progress_factor: 2.0
    spin_penalty: 0.0
    back_penalty: 0.0
    layout: open
    corridor_width: 3.0
    corridor_length: 12.0
    corner_arm_width: 2.5
    corner_arm_length: 6.0
    wall_thickness: 0.2
    layout_angle: 0.0
    layout_mirror: 0.0
    obstacles: []
  laser:
    num_beams: 1440
    fov: 6.283185307179586
    range_min: 0.0
    range_max: 25.0
  grid:
    size: 50
    resolution: 0.2
    fov_radius: 3.0
    heading_aligned: false
  detector:
    miss_prob: 0.0
    false_positives: 0.0
    position_noise: 0.0
    latency_steps: 0
  tracker:
    alpha: 1.0
    max_gap: 1
  grid_source: scan
  obs_frames: 4
  gt_frames: 1
  grid_dtype: uint8
  num_threads: 1
robot_orca:
  neighbor_dist: 10.0
  max_neighbors: 10
  time_horizon: 5.0
  time_horizon_obst: 5.0
  safety_space: 0.15
  pref_speed: 2.0
  responsibility: 0.5
model:
  encoder: cnn
  grid_input: obs
  sequence: false
  channels:
  - 8
  - 16
  - 32
  - 16
  latent_dim: 128
  state_embed: 16
  rnn_input: 64
  rnn_hidden: 128
  actor_hidden: 128
  critic_hidden:
  - 128
  - 32
  action_dist: gaussian
  state_frame: world
  rl_features: false
  prior: ''
  shield: ''
ppo:
  num_envs: 32
  num_steps: 32
  update_epochs: 5
  num_minibatches: 8
  seq_len: 8
  clip_coef: 0.2
  clip_vloss: false
  vf_coef: 0.5
  ent_coef: 0.0
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 0.0003
  adam_eps: 1.0e-05
  max_grad_norm: 0.5
  total_steps: 15000000
  pas_coef: 0.1
  kl_coef: 0.00025
  est_coef: 0.0
  rl_trains_encoder: true
  encoder_epochs: 1
  norm_refresh_stride: 4
  gt_vae: runs/gt_vae_fast/gt_vae.pt
  anneal_lr: true
  anneal_knee_frac: 0.75
  anneal_knee_lr: 3.0e-05
  imitation: ''
  imitation_coef: 1.0
  imitation_frac: 0.5
pretrain:
  train_episodes: 1000
  val_episodes: 100
  test_episodes: 200
  train_seed_base: 100000
  val_seed_base: 200000
  test_seed_base: 300000
  epochs: 300
  patience: 0
  min_delta: 0.002
  batch_size: 16
  learning_rate: 0.001
  weight_decay: 1.0e-05
  kl_coef: 0.00025
  driver: gt-orca
  init: ''
eval:
  episodes: 500
  seed_base: 1000
  num_envs: 50
  val_episodes: 100
  val_seed_base: 0
  is_thresholds:
  - 0.4
  - 0.6
train:
  seed: 2
  train_seed_base: 2000
  device: auto
  torch_threads: 1
  log_interval: 10
  val_interval: 225
  checkpoint_interval: 75
  async_collect: true
  keep_top: 12
