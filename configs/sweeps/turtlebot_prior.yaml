# The Turtlebot policy as a correction of obs-orca (docs/results/turtlebot_prior/): the best
# design of docs/results/turtlebot_frames/ (tb-body) with one change, model.prior: obs-orca.
# The action mean is obs-orca's action in the same state plus the network's output, which starts
# at 0 (the untrained mean policy is obs-orca), exploring with std 0.3 of u at the start. Why:
# docs/results/turtlebot_imitation/ shows the network fits obs-orca's actions on obs-orca's own
# frames as well as obs-orca's inputs allow, yet every policy that must compute them itself
# (PPO, imitation, DAgger) drifts into states where its errors compound and stays at 64-76%.
# The same preset, budget and test seeds as turtlebot_frames, whose tb-body row is the baseline.
#   python -m pas.sweep --config configs/sweeps/turtlebot_prior.yaml \
#       --out docs/results/turtlebot_prior/sweep --num-cpus 2
name: turtlebot_prior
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
  tb-prior:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      env: {grid: {heading_aligned: true}}
      model: {action_dist: squashed, state_frame: robot, prior: obs-orca}
      ppo: {gt_vae: docs/results/turtlebot_frames/gt_vae_aligned/gt_vae.pt}
  # The same with the detector's faults drawn per episode up to the third level of
  # docs/results/faults/ (configs/robust.yaml's ranges): tb-prior follows obs-orca under faults
  # (docs/results/turtlebot_prior/faults/), where obs-orca loses 43 points; here the correction
  # meets them in training.
  tb-prior-faults:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      env:
        grid: {heading_aligned: true}
        detector: {miss_prob: [0.0, 0.2], position_noise: [0.0, 0.1], false_positives: [0.0, 0.5],
                   latency_steps: [0, 1]}
      model: {action_dist: squashed, state_frame: robot, prior: obs-orca}
      ppo: {gt_vae: docs/results/turtlebot_frames/gt_vae_aligned/gt_vae.pt}
