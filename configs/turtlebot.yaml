# The Turtlebot 2i (unicycle) variant (SPEC section 2, upstream values); overrides only.
# The same values as pas.sim.envs.TURTLEBOT_OVERRIDES (tests/test_config.py checks that they agree).
#
# Use:  python -m pas.evaluate --method gt-orca --config configs/turtlebot.yaml --out result.json
env:
  scenario:
    kinematics: unicycle       # actions: (dv [m/s], dtheta [rad]) per step
    robot_max_speed: 0.5       # [m/s]; |dv| <= unicycle_max_dv = 0.1, |dtheta| <= 0.25 rad
    num_humans: 4
    human_radius_min: 0.3      # every human 0.3 m
    human_radius_max: 0.3
    human_speed_min: 0.5       # every human 0.5 m/s
    human_speed_max: 0.5
    orca_safety_space: 0.25    # humans' ORCA safety space [m]
    spin_penalty: 2.0          # reward -= 2 dtheta^2
    back_penalty: 2.0          # reward -= 2 |v| when v < 0
robot_orca:
  pref_speed: 0.5              # the ORCA robot at the Turtlebot's speed limit [m/s]
