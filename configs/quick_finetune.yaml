# Second stage of the shipped quick PaS-VAE policy (docs/results/pas_vae): 250k more steps at a
# small learning rate (3e-5, linear to 0) from the best checkpoint of a configs/quick.yaml run.
# The first stage's learning rate only reached 1e-4 and below in its last third, which is where
# it improved most; this continues there without the jump of a restarted schedule.
#   python -m pas.train --config configs/quick.yaml --out runs/quick_pas_vae          # ~65 min
#   python -m pas.train --config configs/quick.yaml --config configs/quick_finetune.yaml \
#       --init-from runs/quick_pas_vae --out runs/quick_pas_vae_ft                    # ~18 min
# (the shipped policy: both with --set ppo.bootstrap_timeouts=false train.seed=1, and
# train.train_seed_base 1000000 and 1500000; docs/results/pas_vae/README.md)
ppo:
  learning_rate: 3.0e-5
  total_steps: 250000
