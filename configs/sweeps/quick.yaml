# The paper's grid (all 8 rows x 3 seeds) at the quick budget: every learned row is its method's
# file (inputs, frame stacks) followed by configs/quick.yaml (its training steps, PPO schedule and
# small 8-16-32-32-16 networks), then the method's identity put back where quick.yaml (written for
# pas-vae) sets it. The VAE rows share the quick GT-VAE, pre-trained once per sweep
# (configs/gt_vae_quick.yaml, ~10 min). 500 test episodes per run. About 1 h per learned run on
# one CPU core here, so ~9 h for the 18 learned runs two at a time on this 2-core machine; smaller:
#   python -m pas.sweep --config configs/sweeps/quick.yaml --out runs/sweep_quick \
#       --set budget.total_steps=30000 --set budget.eval_episodes=100 --set seeds=[0,1] \
#       --gt-vae runs/gt_vae_quick/gt_vae.pt
name: quick
seeds: [0, 1, 2]
budget:                     # no total_steps: each run keeps configs/quick.yaml's ppo.total_steps
  eval_episodes: 500
eval:
  num_envs: 50
  is_stride: 1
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
