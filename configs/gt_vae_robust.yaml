# The GT-VAE of configs/robust.yaml: the crowd of that preset (2 to 15 humans who do not see the
# robot; the detector's faults do not touch G_t), fine-tuned from the
# converged GT-VAE of the paper's crowd (docs/results/paper_table/gt_vae/) rather than trained
# from scratch, which took 100 epochs there. An overlay on configs/gt_vae_fast_converged.yaml:
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/gt_vae_robust.yaml \
#       --out runs/gt_vae_robust
env:
  scenario:
    num_humans: [2, 15]
pretrain:
  init: docs/results/paper_table/gt_vae/gt_vae.pt
  epochs: 15
  patience: 3
