# The Turtlebot policy choosing its velocity command (docs/results/turtlebot_command/): the best
# design of docs/results/turtlebot_frames/ (tb-body: the robot state and the grids in the robot's
# frame, the GT-VAE of heading-aligned grids) with one change, the action: tb-body samples the
# step (dv, dtheta) inside the limits (model.action_dist: squashed), tb-command the command sent
# to the base (a target speed within +-0.5 m/s and the turn, as cmd_vel; the step towards the
# target is clipped to the base's 0.1 m/s, model.action_dist: command). The same preset, budget
# and test seeds as turtlebot_frames, whose tb-body row is the baseline of the paired tests.
#   python -m pas.sweep --config configs/sweeps/turtlebot_command.yaml \
#       --out docs/results/turtlebot_command/sweep --num-cpus 2
name: turtlebot_command
seeds: [0, 1, 2]
budget:
  total_steps: 500736       # as configs/sweeps/turtlebot_frames.yaml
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
  tb-command:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      env: {grid: {heading_aligned: true}}
      model: {action_dist: command, state_frame: robot}
      ppo: {gt_vae: docs/results/turtlebot_frames/gt_vae_aligned/gt_vae.pt}
