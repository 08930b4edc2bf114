# The Turtlebot's action distribution (docs/results/turtlebot_actions/): upstream's Gaussian on the
# env's action (clipped by the env to dv within ±0.1 m/s and dtheta within ±0.25 rad per step)
# against the squashed distribution inside those limits (model.action_dist), one change at a
# time: the same preset as the shipped Turtlebot policy (configs/quick_fast.yaml +
# configs/turtlebot.yaml), its GT-VAE, three seeds each, 500k env steps (the length of the
# earlier one-seed trials); no selection (its 13 x 400 episodes would double a run's time): the
# best validation checkpoint is tested on the 500 Turtlebot test seeds, and the validation
# curves (progress.csv) compare the two.
#   python -m pas.sweep --config configs/sweeps/turtlebot_actions.yaml \
#       --out docs/results/turtlebot_actions/sweep --num-cpus 2
# One run took about 16 min here, sharing the two cores with another training.
name: turtlebot_actions
seeds: [0, 1, 2]
budget:
  total_steps: 500736       # 489 updates of 1024 frames
  eval_episodes: 500
  select_episodes: 0
eval:
  num_envs: 50
  is_stride: 5
resources:                  # one run at a time: its learner and its actor thread take both cores
  num_cpus: 2
  num_gpus: 0
max_retries: 1
gt_vae:
  checkpoint: docs/results/pas_vae_turtlebot/previous/gt_vae.pt
methods:
  obs-orca:                 # deterministic on the test seeds: one run is the row
    config: [configs/turtlebot.yaml]
    overrides:
      env: {grid: {size: 50, resolution: 0.2}}
    seeds: [0]
  tb-gaussian:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
  tb-squashed:
    method: pas-vae
    config: [configs/quick_fast.yaml, configs/turtlebot.yaml]
    overrides:
      model: {action_dist: squashed}
