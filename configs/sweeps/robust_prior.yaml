# The robust preset's policy as a correction of obs-orca (docs/results/pas_vae_robust/): the
# paper's PaS-VAE on the fast loop with configs/robust.yaml (2 to 15 humans who never see the
# robot, detector faults per episode) and one change, model.prior: obs-orca. The action mean is
# obs-orca's action in the same state plus the network's output, which starts at 0, so the
# untrained mean policy is obs-orca, the baseline it must beat at every crowd size. 1e6 env
# steps, a third of the robust preset's (the learning rate decays over them); selection by
# pas.select on 400 episodes of the randomised crowd as for the robust seeds.
#   python -m pas.sweep --config configs/sweeps/robust_prior.yaml \
#       --out docs/results/pas_vae_robust/prior_sweep --num-cpus 2
name: robust_prior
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
  robust-prior:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/robust.yaml]
    overrides:
      model: {prior: obs-orca}
      train: {val_interval: 15, checkpoint_interval: 15}
