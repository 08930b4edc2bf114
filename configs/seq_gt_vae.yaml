# Seq-GT-VAE (the oracle): the PaS-VAE fed the stack of the last 4 ground-truth grids G_t.
# Paper / upstream hyperparameters (SPEC section 4, upstream notes 4-5): every default lives in
# python/pas/config.py (12 envs x 30 steps, 5 epochs, 2 minibatches of 6 whole-env sequences,
# clip 0.2 also on the value, lr 1e-5, 15e6 steps); this file states the method and its inputs.
method: seq-gt-vae
env:
  gt_frames: 4                    # the env stacks G_{t-3..t}; the last is the PaS target's G_t
model:
  encoder: vae
  grid_input: gt
  sequence: true
  channels: [32, 64, 128, 64, 32]
ppo:
  total_steps: 15000000
  gt_vae: runs/gt_vae/gt_vae.pt
  pas_coef: 0.005555555555555556
  kl_coef: 0.00025
