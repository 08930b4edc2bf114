# The CI sweep (tests/test_sweep.py): 2 rows x 2 seeds, 256 training steps, 10 test episodes.
# Checks the machinery (Ray tasks, retries, resume, skipping, the report), not the methods.
#   python -m pas.sweep --config configs/sweeps/tiny.yaml --out runs/sweep_tiny --num-cpus 2
name: tiny
seeds: [0, 1]
budget:
  total_steps: 256          # 4 updates of 4 envs x 16 steps
  eval_episodes: 10
  select_episodes: 4        # pas.select replays the run's checkpoints on 4 episodes first
eval:
  num_envs: 10
  is_stride: 4              # IS on every 4th step (cheaper; 0 = none)
resources:                  # per run
  num_cpus: 1
  num_gpus: 0
max_retries: 2
methods:
  gt-orca:
    config: [configs/paper.yaml]
  obs-fe:
    config: [configs/obs_fe.yaml]
    overrides:
      model: {channels: [8, 16, 32, 32, 16]}
      ppo: {num_envs: 4, num_steps: 16, num_minibatches: 2, update_epochs: 2}
      eval: {val_episodes: 4}
      train: {val_interval: 2, checkpoint_interval: 1, log_interval: 1, torch_threads: 1}
