# The paper's table: all 8 rows x 3 seeds at the paper budget (15e6 training steps per learned
# run, 500 test episodes on seeds 1000..1499), the shared GT-VAE pre-trained once per sweep with
# the upstream schedule (configs/gt_vae.yaml). ~115 h per learned run on 2 CPU cores: a cluster
# job (docs/sweeps.md).
#   python -m pas.sweep --config configs/sweeps/paper.yaml --out runs/sweep_paper --address HEAD:6379
# Paths are relative to the repository root (the folder the sweep is started from).
name: paper
seeds: [0, 1, 2]            # train.seed of every run; the ORCA rows are deterministic (SE 0)
budget:
  total_steps: 15000000     # ppo.total_steps of every learned run (paper)
  eval_episodes: 500        # test episodes per run (paper)
eval:
  num_envs: 50
  is_stride: 1              # image similarity on every step (0: none)
resources:                  # per run; e.g. --set resources.num_gpus=1 on GPU nodes
  num_cpus: 2
  num_gpus: 0
max_retries: 2              # a failed / preempted run is retried from its last checkpoint
gt_vae:                     # pre-trained once into OUT/gt_vae, shared by the VAE rows
  config: [configs/gt_vae.yaml]
methods:
  gt-orca:
    config: [configs/paper.yaml]
  obs-orca:
    config: [configs/paper.yaml]
  obs-fe:
    config: [configs/obs_fe.yaml]
  gt-fe:
    config: [configs/gt_fe.yaml]
  seq-obs-fe:
    config: [configs/seq_obs_fe.yaml]
  seq-gt-fe:
    config: [configs/seq_gt_fe.yaml]
  pas-vae:
    config: [configs/pas_vae.yaml]
  seq-gt-vae:
    config: [configs/seq_gt_vae.yaml]
