# Toward a Turtlebot recipe that converges (docs/results/turtlebot_long/): the best design of
# docs/results/turtlebot_frames/ (tb-body: squashed actions, the robot state and the grids in the
# robot's frame, the GT-VAE of heading-aligned grids) trained four times as long, 2M env steps,
# with the selection of the shipped policies (pas.select on 400 episodes), three seeds.
#   python -m pas.sweep --config configs/sweeps/turtlebot_long.yaml \
#       --out docs/results/turtlebot_long/sweep --num-cpus 2
name: turtlebot_long
seeds: [0, 1, 2]
budget:
  total_steps: 2000896      # 1954 updates of 1024 frames
  eval_episodes: 500
  select_episodes: 400
eval:
  num_envs: 50
  is_stride: 5
resources:
  num_cpus: 2
  num_gpus: 0
max_retries: 1
methods:
  tb-body:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      env: {grid: {heading_aligned: true}}
      model: {action_dist: squashed, state_frame: robot}
      ppo: {gt_vae: docs/results/turtlebot_frames/gt_vae_aligned/gt_vae.pt}
      train: {val_interval: 30, checkpoint_interval: 10}
