# The shipped Turtlebot policy's design (docs/results/pas_vae_turtlebot/, docs/results/turtlebot_prior/):
# a PaS-VAE that corrects obs-orca (model.prior, docs/learning.md) on heading-aligned grids, with
# squashed step actions and the state in the robot's frame, 500,736 env steps. An overlay, after
# configs/quick_fast.yaml and configs/turtlebot.yaml:
#   python -m pas.train --config configs/quick_fast.yaml --config configs/turtlebot.yaml \
#       --config configs/turtlebot_prior.yaml --out runs/turtlebot
# Its GT-VAE is the shipped policy's (fine-tuned on this crowd's heading-aligned grids,
# configs/gt_vae_turtlebot_aligned.yaml; found from any folder).
env:
  grid:
    heading_aligned: true
model:
  action_dist: squashed
  state_frame: robot
  prior: obs-orca
ppo:
  gt_vae: docs/results/pas_vae_turtlebot/gt_vae.pt
  total_steps: 500736
