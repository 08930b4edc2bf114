# The paper's grid (all 8 rows) at a budget this 2-core machine runs in about an hour: every
# learned row is its method's file (inputs, frame stacks) followed by configs/quick.yaml (its PPO
# schedule and small 8-16-32-32-16 networks), then the method's identity put back where quick.yaml
# (written for pas-vae) sets it. The VAE rows share one quick GT-VAE, pre-trained once per sweep
# (configs/gt_vae_quick.yaml, ~10 min) unless --gt-vae names one. 500 test episodes per run.
# 80k training steps per learned run (about 7 min on one core), 2 seeds: 12 learned runs. That is
# 1/12 of quick.yaml's 1M steps, so these rows compare methods early in training, not converged.
# The full quick budget (1M steps x 3 seeds, 18 runs of ~1 h on one core) is
#   python -m pas.sweep --config configs/sweeps/quick.yaml --out runs/sweep_quick_full \
#       --set budget.total_steps=1000000 --set seeds=[0,1,2]
# and the paper budget is configs/sweeps/paper.yaml (a cluster: docs/sweeps.md).
name: quick
seeds: [0, 1]
budget:
  total_steps: 80000        # overrides ppo.total_steps of every learned row (lr decays over it)
  eval_episodes: 500
eval:
  num_envs: 50
  is_stride: 5              # image similarity on every 5th step: the decoded estimate's IS costs
                            # a decoder pass per frame
resources:                  # per run: the quick preset trains on one torch thread
  num_cpus: 1
  num_gpus: 0
max_retries: 2
gt_vae:
  config: [configs/gt_vae_quick.yaml]
  overrides:
    train: {torch_threads: 1}
methods:
  gt-orca:
    config: [configs/paper.yaml]
  obs-orca:
    config: [configs/paper.yaml]
  obs-fe:
    config: [configs/obs_fe.yaml, configs/quick.yaml]
    overrides:
      model: {encoder: cnn, grid_input: obs, sequence: false}
  gt-fe:
    config: [configs/gt_fe.yaml, configs/quick.yaml]
    overrides:
      model: {encoder: cnn, grid_input: gt, sequence: false}
  seq-obs-fe:
    config: [configs/seq_obs_fe.yaml, configs/quick.yaml]
    overrides:
      model: {encoder: cnn, grid_input: obs, sequence: true}
  seq-gt-fe:
    config: [configs/seq_gt_fe.yaml, configs/quick.yaml]
    overrides:
      model: {encoder: cnn, grid_input: gt, sequence: true}
  pas-vae:
    config: [configs/quick.yaml]
  seq-gt-vae:
    config: [configs/seq_gt_vae.yaml, configs/quick.yaml]
    overrides:
      model: {encoder: vae, grid_input: gt, sequence: true}
