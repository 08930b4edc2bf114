<!-- The whole deployment chain on one machine: fake robot (core crowd + laser + base), pas_driver,
     the lcm hub on 127.0.0.1 and the inference process. Needs ROS_PACKAGE_PATH to include
     <build>/ros (package pas_ros, made by the CMake build). Example:

       roslaunch launch/sim.launch model:=$PWD/policy.ts kinematics:=holonomic

     The driver takes its grid, time step and kinematics from the model; kinematics must be the
     model's (it also sets up the fake robot): pas_driver and pas.infer each refuse a mismatch at
     start-up with one line, and roslaunch stops (the driver is required). Without model
     (with_infer:=false), the driver uses the defaults of launch/driver_params.yaml.

     The fake robot publishes its episode goal once at start (auto_goal, default true), so the
     chain runs hands-free; with auto_goal:=false the robot waits for a goal, e.g. RViz's
     "2D Nav Goal" or `rostopic pub -1 /move_base_simple/goal geometry_msgs/PoseStamped
     "{header: {frame_id: map}, pose: {position: {x: 2.0, y: 1.0}, orientation: {w: 1.0}}}"`.
     A scenario with walls: config:=$PWD/configs/corridor.yaml (or corner.yaml, or any
     configuration file of the project's, or a run folder's config.yaml) makes the fake robot
     play that file's env.scenario, env.laser and env.detector as python -m pas.evaluate plays a
     config file (docs/walls.md, "On the robot"); the driver paints the scan's wall returns into
     the grid. The file's grid side (env.grid, heading_aligned among it, and obs_frames) is the
     driver's, which takes it from the model's metadata, not from the file.

     roslaunch's ros-args option lists every argument with its default. -->
<launch>
  <arg name="model" default="" doc="TorchScript policy written by python -m pas.export, given to the driver and pas.infer (default empty: the driver uses its default grid, start pas.infer yourself)"/>
  <arg name="with_infer" default="true" doc="start pas.infer here (default true; false: start it yourself, e.g. to kill it in a test)"/>
  <arg name="kinematics" default="holonomic" doc="holonomic (paper robot, the default) or unicycle (Turtlebot); must be the model's: the driver and pas.infer refuse another at start-up"/>
  <arg name="lcm_port" default="7700" doc="lcm hub port on 127.0.0.1 (default 7700)"/>
  <arg name="with_hub" default="true" doc="start the lcm hub here (default true)"/>
  <arg name="seed" default="1000" doc="fake robot episode seed: start, goal and crowd (default 1000)"/>
  <arg name="config" default="" doc="a configuration file of the project's (an absolute path, e.g. $PWD/configs/corridor.yaml) whose env.scenario (layout, walls, crowd), env.laser and env.detector the fake robot plays over its defaults; its kinematics must be this file's kinematics argument (default empty: the open circle crossing)"/>
  <arg name="start_half_width" default="5.0" doc="fake robot start ~ U[-w, w)^2 [m] (default 5.0)"/>
  <arg name="min_start_goal_dist" default="6.0" doc="fake robot goal at least this far from the start [m] (default 6.0)"/>
  <arg name="auto_goal" default="true" doc="the fake robot publishes its episode goal once, latched, on move_base_simple/goal, so the robot drives off without RViz (default true; false: give goals yourself)"/>
  <arg name="publish_detections" default="true" doc="fake robot publishes DR-SPAAM-like detections (default true; false: the driver's cluster detector)"/>
  <arg name="trace" default="" doc="fake robot ground-truth CSV (default empty: none)"/>
  <arg name="latency_log" default="" doc="driver latency CSV (default empty: none)"/>
  <arg name="record_bag" default="" doc="record the driver's inputs (scan, dr_spaam_detections, odom, /tf, /tf_static, move_base_simple/goal) and its receipt log (pas_driver/receipts) with rosbag record into this .bag file, an absolute path (nodes run in ROS_HOME), for python -m pas.replay (default empty: no recording)"/>
  <arg name="core_timing" default="false" doc="play the core env's episode of seed: the crowd steps at the core's 0.25 s with one scan per step, and the world holds until the first command (default false: 20 Hz crowd, 10 Hz scans, starts at once)"/>
  <arg name="holonomic" value="$(eval kinematics == 'holonomic')" doc="derived from kinematics, not settable"/>
  <arg name="max_linear_speed" default="$(eval 2.0 if holonomic else 0.5)" doc="driver and fake robot speed limit [m/s] (default 2.0 holonomic, 0.5 unicycle)"/>
  <arg name="max_linear_accel" default="$(eval 2.0 if holonomic else 0.8)" doc="driver acceleration limit [m/s^2] (default 2.0 holonomic, 0.8 unicycle)"/>
  <arg name="person_radius" default="$(eval 0.35 if holonomic else 0.3)" doc="disk the driver paints per detection [m] (default 0.35 holonomic, 0.3 unicycle)"/>
  <arg name="robot_orca_pref_speed" default="$(eval 2.0 if holonomic else 0.5)" doc="preferred speed of the driver's obs-orca action (observation_t.obs_orca_action), config robot_orca.pref_speed [m/s] (default 2.0 holonomic, 0.5 unicycle, the presets'); passed only without a model: a policy that corrects obs-orca brings its own"/>

  <node if="$(arg with_hub)" pkg="pas_ros" type="pas_lcm_hub" name="lcm_hub"
        args="$(arg lcm_port)" required="true"/>

  <!-- clear_params: a config of an earlier launch on the same master must not stay behind -->
  <node pkg="pas_ros" type="pas_fake_robot" name="fake_robot" output="screen" required="true"
        clear_params="true">
    <rosparam if="$(eval config != '')" command="load" file="$(arg config)"/>
    <param name="kinematics" value="$(arg kinematics)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="start_half_width" value="$(arg start_half_width)"/>
    <param name="min_start_goal_dist" value="$(arg min_start_goal_dist)"/>
    <param name="robot_max_speed" value="$(arg max_linear_speed)"/>
    <param name="base_max_accel" value="$(eval 1.0 if holonomic else 0.4)"/>
    <param name="publish_detections" value="$(arg publish_detections)"/>
    <param name="publish_goal" value="$(arg auto_goal)"/>
    <param name="sim_rate" value="$(eval 4.0 if core_timing else 20.0)"/>
    <param name="scan_every" value="$(eval 1 if core_timing else 2)"/>
    <param name="hold_until_command" value="$(arg core_timing)"/>
    <param name="trace_path" value="$(arg trace)"/>
    <remap from="detections" to="dr_spaam_detections"/>
  </node>

  <node pkg="pas_ros" type="pas_driver" name="pas_driver" output="screen" required="true">
    <rosparam command="load" file="$(dirname)/driver_params.yaml"/>
    <param name="lcm_url" value="tcpq://127.0.0.1:$(arg lcm_port)"/>
    <param name="model" value="$(arg model)"/>
    <param name="kinematics" value="$(arg kinematics)"/>
    <param name="max_linear_speed" value="$(arg max_linear_speed)"/>
    <param name="max_linear_accel" value="$(arg max_linear_accel)"/>
    <param name="person_radius" value="$(arg person_radius)"/>
    <!-- obs-orca's values of the scenario the fake robot plays; a model brings those it was
         trained with (launch/driver_params.yaml) -->
    <param if="$(eval model == '')" name="robot_max_speed" value="$(arg max_linear_speed)"/>
    <param if="$(eval model == '')" name="robot_orca_pref_speed" value="$(arg robot_orca_pref_speed)"/>
    <param name="latency_log" value="$(arg latency_log)"/>
    <remap from="detections" to="dr_spaam_detections"/>
  </node>

  <node if="$(arg with_infer)" pkg="pas_ros" type="pas_infer" name="pas_infer" output="screen"
        args="--model $(arg model) --kinematics $(arg kinematics) --lcm-url tcpq://127.0.0.1:$(arg lcm_port)"/>

  <!-- The driver's inputs as it subscribes to them, and its receipt log, the order in which it
       handled them (docs/deployment.md, "Replay"). -->
  <node if="$(eval record_bag != '')" pkg="rosbag" type="record" name="record_driver_inputs"
        args="--tcpnodelay -O $(arg record_bag) scan dr_spaam_detections odom /tf /tf_static move_base_simple/goal pas_driver/receipts"/>
</launch>
