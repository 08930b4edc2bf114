# PaS-VAE in about an hour on this 2-core CPU (the paper preset is configs/pas_vae.yaml: 15e6
# steps, ~115 h here). Pair it with the GT-VAE of configs/gt_vae_quick.yaml (same channels):
#   python -m pas.pretrain --config configs/gt_vae_quick.yaml --out runs/gt_vae_quick
#   python -m pas.train --config configs/quick.yaml --out runs/quick_pas_vae
# One run of this file took 39-78 min here, by machine; at that budget its policies mostly do not
# reach obs-orca (docs/learning.md, third to thirteenth rounds). With
# ppo.anneal_knee_frac=0.75 ppo.anneal_knee_lr=3e-5 ppo.gamma=0.995 the median of eight seeds
# ties it, and seed 7 beat it significantly (88.6%, docs/results/quick_1h/gm_s7).
# The shipped policy (docs/results/pas_vae) is a 1M-step run of this preset on seed 1 with
# ppo.bootstrap_timeouts=false, plus a 250k-step fine-tuning stage, configs/quick_finetune.yaml
# (83 min in all).
# Networks, losses and env are the paper's; each change below says why (docs/learning.md has the
# measurements).
method: pas-vae
model:
  encoder: vae
  grid_input: obs
  sequence: true
  channels: [8, 16, 32, 32, 16]   # paper 32-64-128-64-32: ~8x cheaper per frame on CPU (SPEC 7)
ppo:
  gt_vae: runs/gt_vae_quick/gt_vae.pt
  total_steps: 1000000            # ~63 min at the ~265 frames/s of one core here (docs/learning.md)
  num_envs: 16                    # paper 12 x 30: more, shorter-correlated data per update
  num_steps: 32
  num_minibatches: 4              # 4 envs x 32 steps = 128 frames per gradient step
  learning_rate: 3.0e-4           # paper 1e-5 suits 15e6 steps; 3e-4 is the usual PPO rate
  anneal_lr: true                 # linear decay to 0 settles the policy within the short budget
  clip_vloss: false               # a 0.2 value clip on returns of ~10 slows the critic a lot
  encoder_epochs: 1               # the big one: the encoder is re-run (and learns from RL + PaS +
                                  # KL) in the first of the 5 PPO epochs only; the others reuse the
                                  # latents acted on, so the CNN runs ~5x per frame, not ~17x
  norm_refresh_stride: 4          # BatchNorm statistics from a quarter of the rollout (within
                                  # 0.03 sd / 8% of the whole's), 0.2 s less per update
  pas_coef: 0.1                   # paper 1/180: a denser signal for the encoder early on (it is
                                  # clipped apart from the policy, so it cannot starve its gradient)
train:
  torch_threads: 1                # measured: with other jobs on the 2 cores, 2 threads ran 2x slower
  val_interval: 30                # ~15k steps between validations (paper 400 updates)
  checkpoint_interval: 10
  keep_top: 3                     # the 3 best validations stay in top/ for python -m pas.select
