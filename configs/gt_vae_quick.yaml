# GT-VAE for configs/quick.yaml: the small encoder/decoder (channels 8-16-32-32-16) that the quick
# policy preset uses, trained in about 10 minutes on 2 CPU cores.
#   python -m pas.pretrain --config configs/gt_vae_quick.yaml --out runs/gt_vae_quick
model:
  channels: [8, 16, 32, 32, 16]     # must equal quick.yaml's model.channels
  latent_dim: 128
pretrain:
  train_episodes: 200               # ~12k frames (upstream 1000 episodes, ~60 frames each)
  val_episodes: 50
  test_episodes: 100
  epochs: 6                         # upstream 300 (~570k steps); here ~4k steps, ~10 min
  batch_size: 16                    # upstream; more steps per epoch than 64 (64 stayed blurry)
  learning_rate: 1.0e-3
  weight_decay: 1.0e-5
  kl_coef: 0.00025
  driver: gt-orca
train:
  torch_threads: 2
