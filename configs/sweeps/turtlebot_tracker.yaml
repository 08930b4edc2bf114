# The Turtlebot policy that corrects obs-orca (tb-prior, configs/sweeps/turtlebot_prior.yaml),
# with the robot's person tracker filtering the detections obs-orca avoids (env.tracker: an
# alpha-beta filter, alpha 0.5, tracks kept over gaps of up to 4 steps; cpp/include/pas/tracker.h).
# Why: under detector faults obs-orca's velocities are finite differences of noisy positions
# (0.05 m of noise is 0.28 m/s per axis) and zero after every missed scan, and the correction
# that tb-prior learns follows obs-orca down (docs/results/turtlebot_prior/faults/). The gains
# were chosen for obs-orca alone on the selection seeds 100-499 (docs/results/turtlebot_tracker/).
#   python -m pas.sweep --config configs/sweeps/turtlebot_tracker.yaml \
#       --out docs/results/turtlebot_tracker/sweep --num-cpus 2
name: turtlebot_tracker
seeds: [0, 1, 2]
budget:
  total_steps: 500736       # as configs/sweeps/turtlebot_prior.yaml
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
  tb-tracked:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      env: {grid: {heading_aligned: true}, tracker: {alpha: 0.5, max_gap: 4}}
      model: {action_dist: squashed, state_frame: robot, prior: obs-orca}
      ppo: {gt_vae: docs/results/turtlebot_frames/gt_vae_aligned/gt_vae.pt}
