# The wall policy inside the obs-orca shield (docs/results/walls/README.md): the sweep of
# configs/sweeps/walls_prior.yaml (the paper's PaS-VAE on the fast loop over both wall scenarios
# as a correction of obs-orca) with one change, model.shield: obs-orca. The policy's action is the
# preferred velocity of obs-orca's ORCA step, and the robot is sent the velocity ORCA chooses
# among the people it detects and the walls it sees. Why: the correction alone ended 23-29 of the
# corridor's 500 test episodes on a wall that obs-orca, which avoids the walls it sees, never
# hits. Same budget, selection and test as walls_prior.yaml.
#   python -m pas.sweep --config configs/sweeps/walls_shield.yaml --out docs/results/walls/shield_sweep \
#       --num-cpus 2
name: walls_shield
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
  walls-shield:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/walls.yaml]
    overrides:
      model: {prior: obs-orca, shield: obs-orca}
      train: {val_interval: 15, checkpoint_interval: 15}
