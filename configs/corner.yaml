# The corner scenario (docs/walls.md): an L junction, the robot in one arm and its goal in the
# other, people coming round the corner towards it, keeping to their right. Overrides only.
#
# Use:  python -m pas.evaluate --method obs-orca --config configs/corner.yaml --out result.json
#       python -m pas.scenario --config configs/corner.yaml --out corner.png   (a look at it)
env:
  scenario:
    layout: corner
    num_humans: 4                  # with 6, little room to step aside (docs/walls.md)
    corner_arm_width: [3.0, 4.0]   # free width of both arms [m], drawn per episode
    corner_arm_length: [5.0, 7.0]  # each arm beyond the junction [m], drawn per episode
    layout_angle: [0.0, 6.283185307179586]  # the whole scene turned about the goal [rad]
    layout_mirror: 0.5             # half the episodes turn right (and keep left)
