# The wall PaS-VAE (docs/walls.md): the paper's PaS-VAE on the fast loop (configs/quick_fast.yaml)
# with configs/walls.yaml, one policy for both wall scenarios (the corridor and the corner, half
# the episodes each, 4 people who never see the robot, the layout drawn per episode), its GT-VAE
# pre-trained on the same scenes first. 2e6 env steps (twice the quick preset's: the walls are
# a new world for it, and the open crowd's curves were still rising at 1e6); selection by
# pas.select on 400 episodes of the mix (seeds 100..499), the test on seeds 1000..1499 of each
# scenario alone (docs/results/walls/README.md).
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/walls.yaml \
#       --config configs/gt_vae_walls.yaml --out runs/gt_vae_walls
#   python -m pas.sweep --config configs/sweeps/walls.yaml --out docs/results/walls/sweep --num-cpus 2
name: walls
seeds: [0, 1, 2]
budget:
  total_steps: 2000000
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
  walls:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/walls.yaml]
    overrides:
      train: {val_interval: 15, checkpoint_interval: 15}
