# The Turtlebot policy learning from obs-orca as well as from its reward
# (docs/results/turtlebot_imitation/): the best design of docs/results/turtlebot_frames/ (tb-body)
# with one change, ppo.imitation: obs-orca. In every state its own rollouts visit, the policy is
# also trained to take the action obs-orca would take there (the squared distance between its
# mean action and obs-orca's, as fractions of the limits), with a weight that decays from 1 to 0
# over the first half of the updates; the second half is PPO alone. Why: pas.collisions scores obs-orca's episodes far above
# the policy's under the policy's own discounted objective (16.6 against 12.0 for tb-body seed 0),
# so the objective prefers the safer robot and PPO does not find it from its own exploration.
# The same preset, budget and test seeds as turtlebot_frames, whose tb-body row is the baseline.
#   python -m pas.sweep --config configs/sweeps/turtlebot_imitation.yaml \
#       --out docs/results/turtlebot_imitation/sweep --num-cpus 2
name: turtlebot_imitation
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
  tb-imitation:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      env: {grid: {heading_aligned: true}}
      model: {action_dist: squashed, state_frame: robot}
      ppo: {gt_vae: docs/results/turtlebot_frames/gt_vae_aligned/gt_vae.pt, imitation: obs-orca}
