<!-- On the Turtlebot 2i: pas_driver, the lcm hub on 127.0.0.1 and the inference process.
     Expects the robot bring-up (Kobuki base + velocity mux, RPLIDAR A3 on `scan`), AMCL on a
     map (TF map -> odom -> base_link), optionally DR-SPAAM publishing /dr_spaam_detections, and
     ROS_PACKAGE_PATH including <build>/ros (package pas_ros). Goals come from RViz's
     "2D Nav Goal" (move_base_simple/goal). Example:

       roslaunch launch/turtlebot2i.launch model:=$HOME/policy.ts -->
<launch>
  <arg name="model" doc="TorchScript policy written by python -m pas.export (unicycle)"/>
  <arg name="lcm_port" default="7700" doc="lcm hub port on 127.0.0.1"/>
  <arg name="cmd_vel" default="/cmd_vel_mux/input/navi" doc="the velocity mux input"/>
  <arg name="scan" default="scan"/>
  <arg name="odom" default="odom"/>
  <arg name="detections" default="/dr_spaam_detections"/>
  <arg name="with_infer" default="true"/>
  <arg name="latency_log" default=""/>

  <node pkg="pas_ros" type="pas_lcm_hub" name="lcm_hub" args="$(arg lcm_port)" required="true"/>

  <node pkg="pas_ros" type="pas_driver" name="pas_driver" output="screen" required="true">
    <rosparam command="load" file="$(dirname)/driver_params.yaml"/>
    <param name="lcm_url" value="tcpq://127.0.0.1:$(arg lcm_port)"/>
    <param name="model" value="$(arg model)"/>
    <param name="kinematics" value="unicycle"/>
    <param name="latency_log" value="$(arg latency_log)"/>
    <remap from="cmd_vel" to="$(arg cmd_vel)"/>
    <remap from="scan" to="$(arg scan)"/>
    <remap from="odom" to="$(arg odom)"/>
    <remap from="detections" to="$(arg detections)"/>
  </node>

  <node if="$(arg with_infer)" pkg="pas_ros" type="pas_infer" name="pas_infer" output="screen"
        args="--model $(arg model) --lcm-url tcpq://127.0.0.1:$(arg lcm_port)"/>
</launch>
