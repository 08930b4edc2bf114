# PaS encoder warm start for configs/quick_frozen.yaml (ours; docs/learning.md): the encoder
# is fitted to the frozen GT-VAE's latents on ORCA-driven episodes before any RL.
#   python -m pas.pretrain_encoder --config configs/quick.yaml \
#       --config configs/pas_encoder_quick.yaml --out runs/pas_encoder_quick
# The seeds are those of the GT-VAE's data (configs/gt_vae_quick.yaml), disjoint from the RL
# training (1e6 ...), validation (0 ...) and test (1000 ...) seeds.
pretrain:
  train_episodes: 200               # ~12k (O_t, G_t) pairs
  val_episodes: 50
  epochs: 10
  batch_size: 32
  learning_rate: 1.0e-3
  weight_decay: 1.0e-5
  driver: gt-orca
train:
  torch_threads: 2
