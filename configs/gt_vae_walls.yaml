# The GT-VAE of configs/walls.yaml: the scenes of both wall scenarios (walls occupied in G_t, as
# people are, docs/walls.md), fine-tuned from the converged GT-VAE of the paper's open crowd
# (docs/results/paper_table/gt_vae/), which never saw a wall, rather than trained from scratch.
# An overlay after configs/gt_vae_fast_converged.yaml and configs/walls.yaml (the scenes):
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/walls.yaml \
#       --config configs/gt_vae_walls.yaml --out runs/gt_vae_walls
pretrain:
  init: docs/results/paper_table/gt_vae/gt_vae.pt
  epochs: 15
  patience: 3
