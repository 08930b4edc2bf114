# The robot's ORCA with CrowdNav's defaults (crowd_nav/configs/policy.config, section "orca"):
# safety space 0, preferred speed 1 m/s, 10 neighbours within 10 m, time horizons 5 s. Most
# papers of this family compare against these; this project's own default (configs/paper.yaml)
# uses the humans' settings with the robot's 2 m/s, the stronger baseline.
#   python -m pas.evaluate --method obs-orca --config configs/paper.yaml \
#       --config configs/robot_orca_crowdnav.yaml --out obs_orca_crowdnav.json
robot_orca:
  neighbor_dist: 10.0
  max_neighbors: 10
  time_horizon: 5.0
  time_horizon_obst: 5.0
  safety_space: 0.0
  pref_speed: 1.0
