# PaS-VAE ("ours" in the paper): PaS encoder on the 4-frame observation stack, PaS matching loss
# against the frozen GT-VAE latent of the current G_t, KL 0.00025.
# Paper / upstream hyperparameters (SPEC section 4, upstream notes 4-5): every default lives in
# python/pas/config.py (12 envs x 30 steps, 5 epochs, 2 minibatches of 6 whole-env sequences,
# clip 0.2 also on the value, lr 1e-5, 15e6 steps); this file states the method and its inputs.
#   python -m pas.pretrain --config configs/gt_vae.yaml --out runs/gt_vae
#   python -m pas.train --config configs/pas_vae.yaml --out runs/pas_vae
method: pas-vae
model:
  encoder: vae
  grid_input: obs
  sequence: true                  # T_O = 4 observation grids, oldest first
  channels: [32, 64, 128, 64, 32]
ppo:
  total_steps: 15000000
  gt_vae: runs/gt_vae/gt_vae.pt   # channels must match
  pas_coef: 0.005555555555555556  # 1/180: upstream's element mean divided again by the batch
  kl_coef: 0.00025
  est_coef: 0.0                   # the estimation-loss ablation: set > 0 (real gradient path)
