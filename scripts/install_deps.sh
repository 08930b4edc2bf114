#!/usr/bin/env bash
# Installs every system and Python dependency on a fresh Debian bookworm machine.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
# What the documented commands need (README "On the robot", docs/deployment.md):
#   roscore, roslaunch, rosrun, rosparam, rosnode: ros-core-dev, python3-roslaunch,
#     python3-rosmaster, python3-rosparam, python3-rosnode, rosbash;
#   rostopic echo / pub of /scan (sensor_msgs), /odom and /pas_driver/grid (nav_msgs), /tf
#     (tf2_msgs), cmd_vel and goals (geometry_msgs): python3-rostopic and python3-*-msgs;
#   record_bag:= of the launch files (rosbag record) and pas_replay (python -m pas.replay reads
#     bags through rosbag_storage): python3-rosbag, librosbag-storage-dev;
#   python -m pas...: python-is-python3 (Debian has no `python` command without it);
#   lcm-gen's Java types and lcm-spy: openjdk-17-jdk-headless (javac) and openjdk-17-jre (the
#     AWT libraries lcm-spy's window needs; the headless packages lack them).
APT_PACKAGES=(
  build-essential pkg-config libeigen3-dev libgtest-dev ffmpeg python-is-python3
  openjdk-17-jdk-headless openjdk-17-jre
  ros-core-dev libroscpp-dev libsensor-msgs-dev libgeometry-msgs-dev libnav-msgs-dev
  libtf2-ros-dev libtf2-dev python3-roslaunch python3-rosmaster python3-rostopic
  python3-rosparam python3-rosnode python3-geometry-msgs rosbash
  python3-sensor-msgs python3-nav-msgs python3-tf2-msgs python3-rosbag librosbag-storage-dev
)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
python3 -m pip install -q -r requirements.txt
