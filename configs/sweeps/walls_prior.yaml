# The wall policy as a correction of obs-orca (docs/results/walls/README.md): the sweep of
# configs/sweeps/walls.yaml (the paper's PaS-VAE on the fast loop over both wall scenarios) with
# one change, model.prior: obs-orca. The action mean is obs-orca's action in the same state plus
# the network's output, which starts at 0, so the untrained mean policy is obs-orca, the baseline
# it must beat (66.6 % in the corridor, 66.4 % in the corner). Why: the paper's design alone
# collided in 93 % of its training episodes after 0.57e6 steps, most of them with people (the
# README). 1e6 env steps, as configs/sweeps/robust_prior.yaml; selection by pas.select on 400
# episodes of the mix (seeds 100..499), the test on seeds 1000..1499 of each scenario alone.
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/walls.yaml \
#       --config configs/gt_vae_walls.yaml --out runs/gt_vae_walls
#   python -m pas.sweep --config configs/sweeps/walls_prior.yaml --out docs/results/walls/prior_sweep \
#       --num-cpus 2
name: walls_prior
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
  walls-prior:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/walls.yaml]
    overrides:
      model: {prior: obs-orca}
      train: {val_interval: 15, checkpoint_interval: 15}
