# Both wall scenarios (docs/walls.md), half the episodes each: the corridor of
# configs/corridor.yaml and the corner of configs/corner.yaml, each with its own ranges, the
# layout drawn per episode, so that one policy learns both. Each layout reads its own keys (the
# corridor's width and length, the corner's arms); the angle and the mirror apply to both (a
# mirrored corridor's people keep left, which configs/corridor.yaml never has). Overrides only.
# An overlay: put it after the method's preset, and pre-train its GT-VAE on the same scenes first
# (configs/gt_vae_walls.yaml), so that G_t's walls are in what the GT-VAE has seen:
#   python -m pas.pretrain --config configs/gt_vae_fast_converged.yaml --config configs/walls.yaml \
#       --config configs/gt_vae_walls.yaml --out runs/gt_vae_walls
#   python -m pas.train --config configs/quick_fast.yaml --config configs/walls.yaml --out runs/walls
# A fixed layout at test time replaces the mix: --set env.scenario.layout=corner is the corner
# in every episode (the corner of configs/corner.yaml, with the same seeds).
env:
  scenario:
    layout: {corridor: 0.5, corner: 0.5}   # drawn per episode
    num_humans: 4                  # with 6, little room to step aside (docs/walls.md)
    corridor_width: [3.0, 4.0]     # corridor: free width [m], drawn per episode
    corridor_length: [12.0, 16.0]  # corridor: [m], drawn per episode
    corner_arm_width: [3.0, 4.0]   # corner: free width of both arms [m], drawn per episode
    corner_arm_length: [5.0, 7.0]  # corner: each arm beyond the junction [m], drawn per episode
    layout_angle: [0.0, 6.283185307179586]  # the whole scene turned about the goal [rad]
    layout_mirror: 0.5             # half the episodes mirrored: the corner turns right, people keep left
ppo:
  gt_vae: runs/gt_vae_walls/gt_vae.pt   # configs/gt_vae_walls.yaml
