# The quick PaS-VAE preset on the cheaper frame and the faster loop: the same method, losses
# and env as configs/quick.yaml, with the encoder on a quarter of the pixels, 8-step training
# sequences and an actor thread beside the learner.
#   python -m pas.pretrain --config configs/gt_vae_fast.yaml --out runs/gt_vae_fast    # ~2 min
#   python -m pas.train --config configs/quick_fast.yaml --out runs/quick_fast     # 14-17 min
#   python -m pas.select --run runs/quick_fast --threads 1
#   python -m pas.bench --training --preset quick_fast --json     # its frames/s here
# Measured (docs/results/quick_fast/): three seeds at 1M steps tested 85.4, 88.6 and 90.2% on the
# 500 test seeds (median 88.6%; quick.yaml: median 81.0% over twelve), at 1994 frames/s against
# quick.yaml's 509 on the same machine (3.9x, docs/performance.md). About 4M steps fit an hour.
method: pas-vae
model:
  encoder: vae
  grid_input: obs
  sequence: true
  channels: [8, 16, 32, 16]       # 4 blocks: 50 -> 25 -> 12 -> 6 -> 3, the 3 x 3 of 100 with 5
env:
  grid:
    size: 50                      # 0.2 m cells over the paper's 10 m: a quarter of the pixels
    resolution: 0.2
ppo:
  gt_vae: runs/gt_vae_fast/gt_vae.pt   # pre-trained on the same 50 x 50 grid (checked)
  total_steps: 1000000
  num_envs: 32                    # 32 x 32 = 1024 frames per update
  num_steps: 32
  num_minibatches: 8              # 128 frames per gradient step and 40 steps per 1024 frames,
                                  # as configs/quick.yaml (20 per 512)
  seq_len: 8                      # each env's 32 steps as 4 sequences of 8 from their stored GRU
                                  # states: the GRU-only steps cost half (docs/performance.md)
  learning_rate: 3.0e-4
  anneal_lr: true
  anneal_knee_frac: 0.75
  anneal_knee_lr: 3.0e-5
  gamma: 0.995
  clip_vloss: false
  encoder_epochs: 1
  norm_refresh_stride: 4
  pas_coef: 0.1
train:
  torch_threads: 1
  async_collect: true             # rollout k+1 collected while learning on k: both cores
  val_interval: 15                # ~15k steps between validations, as configs/quick.yaml
  checkpoint_interval: 5
  keep_top: 12
