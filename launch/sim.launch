<!-- The whole deployment chain on one machine: fake robot (core crowd + laser + base), pas_driver,
     the lcm hub on 127.0.0.1 and the inference process. Needs ROS_PACKAGE_PATH to include
     <build>/ros (package pas_ros, made by the CMake build). Example:

       roslaunch launch/sim.launch model:=$PWD/policy.ts kinematics:=holonomic

     The driver takes its grid, time step and kinematics from the model; kinematics must be the
     model's (it also sets up the fake robot): pas_driver refuses a mismatch at start-up, and
     roslaunch stops (the driver is required). Without model (with_infer:=false), the driver
     uses the defaults of launch/driver_params.yaml. -->
<launch>
  <arg name="model" default="" doc="TorchScript policy written by python -m pas.export"/>
  <arg name="with_infer" default="true" doc="start pas.infer here (false: start it yourself)"/>
  <arg name="kinematics" default="holonomic" doc="holonomic (paper robot) or unicycle (Turtlebot)"/>
  <arg name="lcm_port" default="7700" doc="lcm hub port on 127.0.0.1"/>
  <arg name="with_hub" default="true" doc="start the lcm hub here"/>
  <arg name="seed" default="1000" doc="fake robot episode seed"/>
  <arg name="start_half_width" default="5.0" doc="robot start ~ U[-w, w)^2 [m]"/>
  <arg name="min_start_goal_dist" default="6.0" doc="[m]"/>
  <arg name="publish_detections" default="true" doc="false: the driver's cluster detector"/>
  <arg name="trace" default="" doc="fake robot ground-truth CSV"/>
  <arg name="latency_log" default="" doc="driver latency CSV"/>
  <arg name="holonomic" value="$(eval kinematics == 'holonomic')"/>
  <arg name="max_linear_speed" default="$(eval 2.0 if holonomic else 0.5)"/>
  <arg name="max_linear_accel" default="$(eval 2.0 if holonomic else 0.8)"/>
  <arg name="person_radius" default="$(eval 0.35 if holonomic else 0.3)"/>

  <node if="$(arg with_hub)" pkg="pas_ros" type="pas_lcm_hub" name="lcm_hub"
        args="$(arg lcm_port)" required="true"/>

  <node pkg="pas_ros" type="pas_fake_robot" name="fake_robot" output="screen" required="true">
    <param name="kinematics" value="$(arg kinematics)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="start_half_width" value="$(arg start_half_width)"/>
    <param name="min_start_goal_dist" value="$(arg min_start_goal_dist)"/>
    <param name="robot_max_speed" value="$(arg max_linear_speed)"/>
    <param name="base_max_accel" value="$(eval 1.0 if holonomic else 0.4)"/>
    <param name="publish_detections" value="$(arg publish_detections)"/>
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
    <param name="latency_log" value="$(arg latency_log)"/>
    <remap from="detections" to="dr_spaam_detections"/>
  </node>

  <node if="$(arg with_infer)" pkg="pas_ros" type="pas_infer" name="pas_infer" output="screen"
        args="--model $(arg model) --lcm-url tcpq://127.0.0.1:$(arg lcm_port)"/>
</launch>
