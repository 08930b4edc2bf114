# The corridor scenario (docs/walls.md): the robot walks along a hallway closed at both ends
# while people walk it both ways, keeping to their right. Overrides only.
#
# Use:  python -m pas.evaluate --method obs-orca --config configs/corridor.yaml --out result.json
#       python -m pas.scenario --config configs/corridor.yaml --out corridor.png   (a look at it)
env:
  scenario:
    layout: corridor
    num_humans: 4                  # with 6, little room to step aside (docs/walls.md)
    corridor_width: [3.0, 4.0]     # free width [m], drawn per episode
    corridor_length: [12.0, 16.0]  # [m], drawn per episode
    layout_angle: [0.0, 6.283185307179586]  # the whole scene turned about the goal [rad]
