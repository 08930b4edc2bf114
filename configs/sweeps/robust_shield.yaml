# The robust preset's policy inside the obs-orca shield (docs/results/pas_vae_robust/): the
# third design (configs/sweeps/robust_prior.yaml: the paper's PaS-VAE on the fast loop with
# configs/robust.yaml and model.prior obs-orca) with one change, model.shield: obs-orca. The
# policy's action is the preferred velocity of obs-orca's ORCA step and the robot is sent the
# velocity ORCA chooses among the people it detects, so a correction cannot steer into a person
# the robot sees; the untrained mean policy is still obs-orca. Same budget and selection as the
# third design.
#   python -m pas.sweep --config configs/sweeps/robust_shield.yaml \
#       --out docs/results/pas_vae_robust/shield_sweep --num-cpus 2
name: robust_shield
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
  robust-shield:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/robust.yaml]
    overrides:
      model: {prior: obs-orca, shield: obs-orca}
      train: {val_interval: 15, checkpoint_interval: 15}
