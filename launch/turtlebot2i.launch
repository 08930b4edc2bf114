<!-- On the Turtlebot 2i: pas_driver, the lcm hub on 127.0.0.1 and the inference process.
     Expects the robot bring-up (Kobuki base + velocity mux, RPLIDAR A3 on `scan`), AMCL on a
     map (TF map -> odom -> base_link), optionally DR-SPAAM publishing /dr_spaam_detections, and
     ROS_PACKAGE_PATH including <build>/ros (package pas_ros). Goals come from RViz's
     "2D Nav Goal" (move_base_simple/goal) in the map frame; a goal with an empty frame_id is
     refused with one warning. A holonomic policy is refused at start-up by pas_driver and
     pas.infer, each with one line, and roslaunch stops. Example:

       roslaunch launch/turtlebot2i.launch model:=$HOME/policy.ts

     roslaunch's ros-args option lists every argument with its default. -->
<launch>
  <arg name="model" doc="TorchScript policy written by python -m pas.export for the unicycle (required, no default); the driver and pas.infer refuse a holonomic one at start-up"/>
  <arg name="lcm_port" default="7700" doc="lcm hub port on 127.0.0.1 (default 7700)"/>
  <arg name="cmd_vel" default="/cmd_vel_mux/input/navi" doc="where the driver's Twist goes (default /cmd_vel_mux/input/navi, the velocity mux input)"/>
  <arg name="scan" default="scan" doc="the RPLIDAR's LaserScan topic (default scan)"/>
  <arg name="odom" default="odom" doc="the Kobuki's Odometry topic (default odom)"/>
  <arg name="detections" default="/dr_spaam_detections" doc="DR-SPAAM's PoseArray (default /dr_spaam_detections; without it the driver's cluster detector is used)"/>
  <arg name="with_infer" default="true" doc="start pas.infer here (default true; false: start it yourself with --kinematics unicycle)"/>
  <arg name="latency_log" default="" doc="driver latency CSV (default empty: none)"/>
  <arg name="record_bag" default="" doc="record the driver's inputs (the scan, odom and detections topics above, /tf, /tf_static, move_base_simple/goal) and its receipt log (pas_driver/receipts) with rosbag record into this .bag file, an absolute path (nodes run in ROS_HOME), for python -m pas.replay (default empty: no recording)"/>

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
        args="--model $(arg model) --kinematics unicycle --lcm-url tcpq://127.0.0.1:$(arg lcm_port)"/>

  <!-- The driver's inputs as it subscribes to them, and its receipt log, the order in which it
       handled them (docs/deployment.md, "Replay"). -->
  <node if="$(eval record_bag != '')" pkg="rosbag" type="record" name="record_driver_inputs"
        args="--tcpnodelay -O $(arg record_bag) $(arg scan) $(arg odom) $(arg detections) /tf /tf_static move_base_simple/goal pas_driver/receipts"/>
</launch>
