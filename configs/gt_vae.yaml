# GT-VAE pre-training, paper / upstream settings (SPEC section 4, upstream notes 4.1 and 4.7).
# Every default lives in python/pas/config.py; this file only states what the run is.
#   python -m pas.pretrain --config configs/gt_vae.yaml --out runs/gt_vae
# Then point the VAE methods at it: ppo.gt_vae: runs/gt_vae/gt_vae.pt
model:
  channels: [32, 64, 128, 64, 32]   # upstream Label_VAE; must match the policy config
  latent_dim: 128
pretrain:
  train_episodes: 1000              # upstream 1000 / 100 / 200 ORCA-driven episodes
  val_episodes: 100
  test_episodes: 200
  epochs: 300                       # upstream
  batch_size: 16
  learning_rate: 1.0e-3
  weight_decay: 1.0e-5
  kl_coef: 0.00025
  driver: gt-orca                   # the robot's ORCA sees every human (upstream: ORCA)
