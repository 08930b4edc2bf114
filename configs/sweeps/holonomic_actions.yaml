# The limit-relative action treatments on the holonomic robot (docs/learning.md, "Actions"):
# configs/quick_fast.yaml (the paper's PaS-VAE on the fast loop, 1e6 env steps) with
# model.action_dist squashed (one seed, stopped: below) or command (three seeds), selected and tested as the committed
# gaussian runs of docs/results/quick_fast/ (s0, s1, s2), which are the reference; the same
# GT-VAE (configs/gt_vae_fast.yaml, pre-trained first).
#   python -m pas.pretrain --config configs/gt_vae_fast.yaml --out runs/gt_vae_fast
#   python -m pas.sweep --config configs/sweeps/holonomic_actions.yaml \
#       --out docs/results/holonomic_actions/sweep --num-cpus 2
name: holonomic_actions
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
  squashed:
    method: pas-vae
    config: [configs/quick_fast.yaml]
    overrides:
      model: {action_dist: squashed}
  # The command treatment (the velocity command inside the speed disk, the step then cut to the
  # acceleration disk as the env does): with squashed the holonomic robot integrates the policy's
  # noise (its velocity is a random walk of the sampled changes); seed 0 of squashed was stopped
  # at 573k steps with a validation success of 0.17 at best (docs/results/holonomic_actions/).
  command:
    method: pas-vae
    config: [configs/quick_fast.yaml]
    overrides:
      model: {action_dist: command}
