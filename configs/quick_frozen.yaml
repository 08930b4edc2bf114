# The quick preset with a warm-started, frozen PaS encoder (ours, not the paper's end-to-end
# encoder; docs/learning.md, "Seventh round"). Applied on top of configs/quick.yaml:
#   python -m pas.pretrain_encoder --config configs/quick.yaml \
#       --config configs/pas_encoder_quick.yaml --out runs/pas_encoder_quick
#   python -m pas.train --config configs/quick.yaml --config configs/quick_frozen.yaml \
#       --out runs/quick_frozen
# The encoder has learnt the PaS matching loss before RL starts, so PPO reads informative latents
# from its first update; frozen, it costs nothing in the update (no encoder epoch, PaS targets
# or BatchNorm refresh), which leaves the GRU and heads to the whole budget.
# Measured (seventh round): much better PaS estimates, but a worse policy than quick.yaml's
# end-to-end encoder in the same hour (test success 66.6% against 76.6%); not a recommended preset.
ppo:
  encoder_init: runs/pas_encoder_quick/pas_encoder.pt
  freeze_encoder: true
  total_steps: 1300000            # ~1 h here at ~355 frames/s (quick.yaml: 1e6 at ~265)
train:
  val_interval: 60                # ~30k steps: a 100-episode validation costs 20-30 s, as much
                                  # as 30 of these cheaper updates
