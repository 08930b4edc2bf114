# pas_driver parameters (private namespace ~). Every parameter the driver reads is here, with
# its default; the defaults themselves live in one typed place, DriverParams in
# cpp/ros/include/pas_ros/driver.h, and are read in one block (DriverParams::from_ros).
# Values below are for a Turtlebot 2i (unicycle, SPEC section 2); launch/sim.launch overrides the
# kinematics and limits for the holonomic paper robot.

# ---- LCM link to the inference process (python -m pas.infer) ---------------------------------
lcm_url: tcpq://127.0.0.1:7700          # tcpq with the lcm hub on this machine; never multicast
lcm_connect_timeout: 15.0               # no hub, or no pas.infer heartbeat, this long: say so once
                                        # (with the command that starts it) and keep trying; the
                                        # robot stays stopped meanwhile [s]
observation_channel: PAS_OBSERVATION    # observation_t out
command_channel: PAS_VELOCITY_CMD       # velocity_cmd_t in
heartbeat_channel: PAS_HEARTBEAT        # heartbeat_t in (logged, never trusted for safety)

# ---- frames ---------------------------------------------------------------------------------------
map_frame: map                          # fixed frame of pose, goal and grid (AMCL's map); a goal
                                        # in another frame, or with an empty frame_id, is refused
base_frame: base_link                   # robot body; pose = TF map -> base_link

# ---- policy input -------------------------------------------------------------------------------
# The driver builds the grid the policy was trained on: with `model` set (the launch files pass
# the same file as pas.infer's --model), kinematics, time step, frames, grid size, resolution,
# field of view and axes and the laser layout come from the model's metadata (metadata.json
# inside the TorchScript archive, written by pas.export). A parameter below that is set
# (uncommented, or given by a launch file) must then agree with the model, else pas_driver
# refuses to start with one line naming each mismatch. Without `model`, the values are these
# defaults (DriverParams) and only pas.infer checks them, and only some: it refuses observations
# of another kinematics, time step, frame count, size or resolution and logs why; the axes, the
# field of view and the laser layout are not in the message.
model: ""                               # TorchScript policy file written by python -m pas.export
# kinematics: unicycle                  # unicycle (v, omega) or holonomic (vx, vy)
# time_step: 0.25                       # observation period = policy control period [s]
# grid_frames: 4                        # T_O, frames in the stack
# grid_size: 100                        # cells per side (e.g. 50 for a 0.2 m preset)
# grid_resolution: 0.1                  # [m per cell] (e.g. 0.2)
# grid_fov_radius: 3.0                  # cells beyond this range are unknown [m]
# grid_heading_aligned: false           # false: grid in the map's axes (paper); true: in the
                                        # robot's (base_link's) axes, each frame in the heading
                                        # of its own time, as env.grid.heading_aligned builds it
# grid_num_beams: 1440                  # the grid builder's beams; incoming scans are resampled
# grid_range_max: 25.0                  # [m]

# ---- people -------------------------------------------------------------------------------------
person_radius: 0.3                      # disk painted per detection [m] (Turtlebot humans: 0.3)
builtin_detector: true                  # laser-cluster detector when no fresh PoseArray arrives
static_returns: true                    # the scan's other returns within grid_fov_radius painted
                                        # occupied, as the simulator paints its wall returns
                                        # (docs/walls.md, "On the robot"): walls, furniture, and
                                        # people the detector missed; false: people only
person_return_margin: 0.1               # a return within person_radius + this of a detection is
                                        # that person's, not static [m] (detector error, bodies
                                        # wider than person_radius)
detections_timeout: 1.0                 # PoseArray older than this is ignored [s]
detections_wait: 0.15                   # a due scan waits this long for its PoseArray [s]
detector_max_range: 3.5                 # cluster detector: ignore returns beyond [m]
detector_jump_distance: 0.15            # split clusters at larger gaps [m]
detector_min_points: 3                  # smaller clusters are noise
detector_min_width: 0.05                # [m]
detector_max_width: 0.9                 # wider clusters are walls or groups [m]

# ---- obs-orca's action (observation_t.obs_orca_action) ------------------------------------------
# Sent with every observation: the simulator's model-based robot (obs-orca) computed by the driver
# from its own inputs (cpp/ros/include/pas_ros/obs_orca.h): the robot's ORCA (the core's planner,
# pas::robot_orca_action) among this observation's detections, each a disk of person_radius with
# the velocity of the tracker below, heading for the goal, without walls (the driver knows no
# polygons). pas.infer gives it to a policy that corrects obs-orca (model.prior) as its prior.
# With `model` set to such a policy, the values of the obs-orca it was trained with come from the
# model's metadata (its config's robot_orca, env.scenario and env.tracker) and one set here must agree, as
# the geometry above; otherwise these (DriverParams' defaults, the Turtlebot's) are used.
# robot_orca_neighbor_dist: 10.0        # robot_orca.neighbor_dist: people considered within [m]
# robot_orca_max_neighbors: 10          # robot_orca.max_neighbors: the nearest this many
# robot_orca_time_horizon: 5.0          # robot_orca.time_horizon [s]
# robot_orca_time_horizon_obst: 5.0     # robot_orca.time_horizon_obst [s]
# robot_orca_safety_space: 0.15         # robot_orca.safety_space: added to every radius [m]
# robot_orca_pref_speed: 0.5            # robot_orca.pref_speed: towards the goal [m/s]
# robot_orca_responsibility: 0.5        # robot_orca.responsibility: its share of each avoidance, in [0, 1]
# robot_radius: 0.3                     # env.scenario.robot_radius [m]
# orca_radius_pad: 0.01                 # env.scenario.orca_radius_pad: added to every radius [m]
# robot_max_speed: 0.5                  # env.scenario.robot_max_speed: ORCA's speed limit [m/s]
# tracker_alpha: 1.0                    # env.tracker.alpha: the alpha-beta filter's gain on each
                                        # person's detections; 1 = velocity = displacement /
                                        # time_step (cpp/include/pas/tracker.h)
# tracker_max_gap: 1                    # env.tracker.max_gap: observations a track survives
                                        # unseen; 1 = none
tracker_gate: 0.75                      # a detection is the same person as a track within this
                                        # distance per observation of the track's gap, nearest
                                        # pairs first [m]: twice a 1.5 m/s walker's 0.25 s step;
                                        # a first sighting stands still (velocity zero)

# ---- safety gate ---------------------------------------------------------------------------------
# Limits are about twice the policy's own (0.4 m/s^2 from dv 0.1 per 0.25 s) so that the gate
# catches faults and never shapes a normal command; speed limits equal the robot's.
max_linear_speed: 0.5                   # |v| (unicycle) or |(vx, vy)| (holonomic) [m/s]
max_angular_speed: 1.0                  # |omega| [rad/s] (dtheta 0.25 per 0.25 s)
max_linear_accel: 0.8                   # speeding up [m/s^2]; braking is never limited
max_angular_accel: 8.0                  # turning faster [rad/s^2]
command_timeout: 0.15                   # a command is fresh this long [s]; + 1/publish_rate <= 0.25
zero_hold: 1.0                          # after a stop, zeros this long, then silence [s]
max_observation_age: 0.6                # commands must answer an observation this recent [s]
publish_rate: 20.0                      # cmd_vel rate while moving or zeroing [Hz], >= 10
scan_timeout: 0.5                       # stop when the last valid scan is older [s]
odom_timeout: 0.5                       # stop when the last odometry is older [s]
tf_timeout: 0.5                         # stop when the newest map -> base_link is older [s]

# ---- goal ------------------------------------------------------------------------------------------
goal_tolerance: 0.3                     # goal reached within this distance [m] (robot radius)
max_goal_distance: 30.0                 # farther goals are rejected [m]

# ---- diagnostics -----------------------------------------------------------------------------------
latency_log: ""                         # CSV of scan -> cmd_vel latency per observation ("" = off)
publish_receipts: true                  # ~receipts (sensor_msgs/TimeReference): one per input
                                        # message and timer tick, in the order handled, for an
                                        # exact replay of a recording (python -m pas.replay)
