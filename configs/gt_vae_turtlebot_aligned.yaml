# A GT-VAE of the Turtlebot variant on heading-aligned grids (env.grid.heading_aligned: the grids
# turn with the robot, its heading up), fine-tuned from the converged GT-VAE of the paper's crowd
# (docs/results/paper_table/gt_vae/). An overlay, after configs/gt_vae_fast_converged.yaml and
# configs/turtlebot.yaml:
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/turtlebot.yaml \
#       --config configs/gt_vae_turtlebot_aligned.yaml --out docs/results/turtlebot_frames/gt_vae_aligned
env:
  grid:
    heading_aligned: true
pretrain:
  init: docs/results/paper_table/gt_vae/gt_vae.pt
  epochs: 15
  patience: 3
