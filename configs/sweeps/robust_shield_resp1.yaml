# The fifth design (configs/sweeps/robust_shield.yaml: the robust preset's PaS-VAE as a correction
# inside the obs-orca shield) with one change, robot_orca.responsibility: 1. The shield's ORCA (and
# the obs-orca prior) then takes the whole avoidance of each person instead of RVO2's half: people
# who do not see the robot do not take the other half. Same budget and selection as the fifth
# design; the obs-orca baseline row stays at RVO2's 0.5.
#   python -m pas.sweep --config configs/sweeps/robust_shield_resp1.yaml \
#       --out docs/results/pas_vae_robust/shield_resp1_sweep --num-cpus 2
name: robust_shield_resp1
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
  robust-shield-r1:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/robust.yaml]
    overrides:
      model: {prior: obs-orca, shield: obs-orca}
      robot_orca: {responsibility: 1.0}
      train: {val_interval: 15, checkpoint_interval: 15}
