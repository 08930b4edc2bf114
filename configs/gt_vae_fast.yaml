# GT-VAE for configs/quick_fast.yaml in about 2 minutes here: the 50 x 50 grid of 0.2 m cells and
# the 4-block encoder/decoder (8-16-32-16) of that preset, trained like configs/gt_vae_quick.yaml
# (200 episodes, 6 epochs). Blurred but positional reconstructions; the run to a flat validation
# loss is configs/gt_vae_fast_converged.yaml.
#   python -m pas.pretrain --config configs/gt_vae_fast.yaml --out runs/gt_vae_fast
#   python -m pas.pretrain --config configs/gt_vae_fast.yaml --config configs/turtlebot.yaml \
#       --out runs/gt_vae_fast_tb                       # the Turtlebot variant's crowd
env:
  grid:
    size: 50                        # must equal quick_fast.yaml's env.grid
    resolution: 0.2
model:
  channels: [8, 16, 32, 16]         # must equal quick_fast.yaml's model.channels
  latent_dim: 128
pretrain:
  train_episodes: 200               # ~12k frames (upstream 1000 episodes, ~60 frames each)
  val_episodes: 50
  test_episodes: 100
  epochs: 6                         # upstream 300; here ~4k steps
  batch_size: 16                    # upstream
  learning_rate: 1.0e-3
  weight_decay: 1.0e-5
  kl_coef: 0.00025
  driver: gt-orca
train:
  torch_threads: 1
