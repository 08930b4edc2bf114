# The shipped Turtlebot policy's design (docs/results/pas_vae_turtlebot/, docs/results/turtlebot_tracker/):
# a PaS-VAE that corrects obs-orca (model.prior, docs/learning.md) on heading-aligned grids, with
# squashed step actions and the state in the robot's frame, obs-orca's velocities from the
# filtered tracker (env.tracker: alpha 0.5, tracks kept over gaps of up to 4 steps; the paper's
# tracker differences positions, which detector noise turns into collisions), 500,736 env
# steps. An overlay, after
# configs/quick_fast.yaml and configs/turtlebot.yaml:
#   python -m pas.train --config configs/quick_fast.yaml --config configs/turtlebot.yaml \
#       --config configs/turtlebot_prior.yaml --out runs/turtlebot
# Its GT-VAE is the shipped policy's (fine-tuned on this crowd's heading-aligned grids,
# configs/gt_vae_turtlebot_aligned.yaml; found from any folder).
env:
  grid:
    heading_aligned: true
  tracker:
    alpha: 0.5
    max_gap: 4
model:
  action_dist: squashed
  state_frame: robot
  prior: obs-orca
ppo:
  gt_vae: docs/results/pas_vae_turtlebot/gt_vae.pt
  total_steps: 500736
