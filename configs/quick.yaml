# PaS-VAE in about an hour on this 2-core CPU (the paper preset is configs/pas_vae.yaml: 15e6
# steps, ~115 h here). Pair it with the GT-VAE of configs/gt_vae_quick.yaml (same channels):
#   python -m pas.pretrain --config configs/gt_vae_quick.yaml --out runs/gt_vae_quick
#   python -m pas.train --config configs/quick.yaml --out runs/quick_pas_vae
#   python -m pas.select --run runs/quick_pas_vae      # replays the 12 kept checkpoints
# One run took 39-78 min here, by machine (1M steps). Across twelve seeds its policies tested
# 60.8-88.6% on the 500 test seeds, median 81.0% (obs-orca 82.4%): the seed moves the result
# more than any change in docs/learning.md did. The quick policy (docs/results/pas_vae_quick) is
# seed 9, the best of them by its selection score: 86.4% on the test seeds on this machine type
# (86.8% on the first one; docs/results/pas_vae_quick/README.md), 87.3% on 2000 fresh ones.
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
  total_steps: 1000000            # 39-78 min at the 213-439 frames/s of one core here, by machine
  num_envs: 16                    # paper 12 x 30: more, shorter-correlated data per update
  num_steps: 32
  num_minibatches: 4              # 4 envs x 32 steps = 128 frames per gradient step
  learning_rate: 3.0e-4           # paper 1e-5 suits 15e6 steps; 3e-4 is the usual PPO rate
  anneal_lr: true                 # linear decay to 0 settles the policy within the short budget
  anneal_knee_frac: 0.75          # ...in two lines: 3e-4 to 3e-5 over the first 75% of the
  anneal_knee_lr: 3.0e-5          # updates, then to 0: a fine-tuning stage inside the run
  gamma: 0.995                    # paper 0.99: a collision 100 steps ahead weighs 0.61, not 0.37,
                                  # so postponing one by pacing at the crowd's edge pays less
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
  keep_top: 12                    # the 12 best validations stay in top/ for python -m pas.select:
                                  # 100 validation episodes rank checkpoints only roughly
