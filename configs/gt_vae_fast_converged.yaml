# GT-VAE for configs/quick_fast.yaml, trained until its validation loss is flat: the 50 x 50 grid
# of 0.2 m cells and the 4-block encoder/decoder (8-16-32-16) of that preset, upstream's episode
# counts and batch, at most 100 epochs, stopping after 5 without a 0.2% improvement.
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --out runs/gt_vae_fast_conv
env:
  grid:
    size: 50                        # must equal quick_fast.yaml's env.grid
    resolution: 0.2
model:
  channels: [8, 16, 32, 16]         # must equal quick_fast.yaml's model.channels
  latent_dim: 128
pretrain:
  train_episodes: 1000              # upstream 1000 / 100 / 200 ORCA-driven episodes
  val_episodes: 100
  test_episodes: 200
  epochs: 100
  patience: 5
  min_delta: 0.002
  batch_size: 16                    # upstream
  learning_rate: 1.0e-3
  weight_decay: 1.0e-5
  kl_coef: 0.00025
  driver: gt-orca
train:
  torch_threads: 1
