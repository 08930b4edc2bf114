# The Turtlebot policy in its own frame (docs/results/turtlebot_frames/), one change at a time on
# top of the squashed actions of docs/results/turtlebot_actions/ (its tb-squashed row, the same
# preset, budget and test seeds, is the baseline the paired tests compare with):
#   tb-robot-state: the robot state in the robot's frame (model.state_frame: robot), the grids
#     still on the world axes, the same GT-VAE as tb-squashed;
#   tb-body: that and grids that turn with the robot (env.grid.heading_aligned), with a GT-VAE
#     of those grids (configs/gt_vae_turtlebot_aligned.yaml), so that everything the policy reads
#     is in its own frame, as are its actions (dv, dtheta).
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/turtlebot.yaml \
#       --config configs/gt_vae_turtlebot_aligned.yaml --out docs/results/turtlebot_frames/gt_vae_aligned
#   python -m pas.sweep --config configs/sweeps/turtlebot_frames.yaml \
#       --out docs/results/turtlebot_frames/sweep --num-cpus 2
name: turtlebot_frames
seeds: [0, 1, 2]
budget:
  total_steps: 500736       # as configs/sweeps/turtlebot_actions.yaml
  eval_episodes: 500
  select_episodes: 0
eval:
  num_envs: 50
  is_stride: 5
resources:
  num_cpus: 2
  num_gpus: 0
max_retries: 1
methods:
  tb-robot-state:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      model: {action_dist: squashed, state_frame: robot}
      ppo: {gt_vae: docs/results/pas_vae_turtlebot/previous/gt_vae.pt}
  tb-body:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      env: {grid: {heading_aligned: true}}
      model: {action_dist: squashed, state_frame: robot}
      ppo: {gt_vae: docs/results/turtlebot_frames/gt_vae_aligned/gt_vae.pt}
