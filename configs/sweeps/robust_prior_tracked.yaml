# The robust prior policy (configs/sweeps/robust_prior.yaml) with the robot's person tracker
# filtering the detections that obs-orca, and so the prior, avoids (env.tracker: an alpha-beta
# filter, alpha 0.5, tracks kept over gaps of up to 4 steps; the gains chosen for the Turtlebot,
# docs/results/turtlebot_tracker/, not re-tuned here). Why: the randomised crowd's detector faults
# make obs-orca's finite-difference velocities noisy and zero after every missed detection, and
# the correction trained there learns to distrust obs-orca also where obs-orca is right
# (docs/results/pas_vae_robust/README.md). 1e6 env steps as robust_prior.yaml.
#   python -m pas.sweep --config configs/sweeps/robust_prior_tracked.yaml \
#       --out docs/results/pas_vae_robust/prior_tracked_sweep --num-cpus 2
name: robust_prior_tracked
seeds: [0, 1, 2]
budget:
  total_steps: 1000000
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
  robust-prior-tracked:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/robust.yaml]
    overrides:
      env: {tracker: {alpha: 0.5, max_gap: 4}}
      model: {prior: obs-orca}
      train: {val_interval: 15, checkpoint_interval: 15}
