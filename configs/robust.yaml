# The robust preset: the crowd of every episode drawn from a range (2 to 15 humans) and the
# detector's faults drawn per episode up to the third level of docs/results/faults/ (miss 20 %,
# noise 0.1 m, 0.5 phantoms per scan, 1 step late). The humans never see the robot in training,
# as in the paper, so that it learns the worst case, where nobody yields: a first version with
# humans who saw it in half of the episodes (env.scenario.robot_visible 0.5; two seeds) collided
# more often than the paper-crowd policy with 2 to 4 humans who do not see it
# (docs/results/pas_vae_robust/README.md). Humans who see the robot are a test setting
# (python -m pas.generalize --visible 0,1).
# An overlay: put it after the method's preset (the paper's PaS-VAE on the fast loop here), and
# pre-train its GT-VAE on the same crowd first:
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/gt_vae_robust.yaml \
#       --out runs/gt_vae_robust
#   python -m pas.train --config configs/quick_fast.yaml --config configs/robust.yaml --out runs/robust
# A fixed setting at test time replaces a range: --set env.scenario.num_humans=10 is ten humans.
env:
  scenario:
    num_humans: [2, 15]
  detector:
    miss_prob: [0.0, 0.2]
    position_noise: [0.0, 0.1]
    false_positives: [0.0, 0.5]
    latency_steps: [0, 1]
ppo:
  gt_vae: runs/gt_vae_robust/gt_vae.pt   # configs/gt_vae_robust.yaml
  total_steps: 3000000          # as the paper table's rows (configs/sweeps/table.yaml)
train:
  val_interval: 45              # 66 validations, on the randomised crowd
  checkpoint_interval: 15
