# Second stage of tt_s1_ft (docs/results/quick_1h/tt_s1_ft), the quick policy shipped before
# the current one: 250k more steps at a small learning rate (3e-5, linear to 0) from the best
# checkpoint of a configs/quick.yaml run. That first stage's learning rate only reached 1e-4 and
# below in its last third, which is where it improved most; this continues there without the
# jump of a restarted schedule. configs/quick.yaml now has such a stretch inside the run (its
# learning-rate knee), and a second stage after it added nothing (docs/learning.md, twelfth
# round); the knee is off here, so this stage is one straight line whatever it follows.
#   python -m pas.train --config configs/quick.yaml --out runs/quick_pas_vae
#   python -m pas.train --config configs/quick.yaml --config configs/quick_finetune.yaml \
#       --init-from runs/quick_pas_vae --out runs/quick_pas_vae_ft
# (tt_s1_ft: both with --set ppo.bootstrap_timeouts=false train.seed=1 and the settings of
# quick.yaml then, ppo.anneal_knee_frac=1 ppo.anneal_knee_lr=0 ppo.gamma=0.99
# train.keep_top=3; train.train_seed_base 1000000 and 1500000; its README)
ppo:
  learning_rate: 3.0e-5
  total_steps: 250000
  anneal_knee_frac: 1.0
  anneal_knee_lr: 0.0
