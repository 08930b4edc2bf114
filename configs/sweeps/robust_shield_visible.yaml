# The sixth design (configs/sweeps/robust_shield_resp1.yaml: the robust preset's PaS-VAE as a
# correction inside the obs-orca shield that takes the whole avoidance) with one change: the
# humans see the robot in half of the training episodes (env.scenario.robot_visible: 0.5), for
# the dense crowds of people who see it, where the sixth design times out more often than
# obs-orca. The same GT-VAE, budget and selection.
#   python -m pas.sweep --config configs/sweeps/robust_shield_visible.yaml \
#       --out docs/results/pas_vae_robust/shield_visible_sweep --num-cpus 2
name: robust_shield_visible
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
  robust-shield-visible:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/robust.yaml]
    overrides:
      model: {prior: obs-orca, shield: obs-orca}
      robot_orca: {responsibility: 1.0}
      env: {scenario: {robot_visible: 0.5}}
      train: {val_interval: 15, checkpoint_interval: 15}
