#!/usr/bin/env bash
# Installs every system and Python dependency on a fresh Debian bookworm machine: Debian's
# packages with apt, then a virtual environment (.venv in the clone, or $PAS_VENV) made from
# Debian's python3 with the Python packages of requirements.txt.
#   PAS_PYTHON=/path/to/python3   the interpreter the environment is made from (default Debian's
#                                 /usr/bin/python3, which sees ROS's Python modules)
#   PAS_TORCH=cpu|cuda|pypi       where torch comes from: cpu = PyTorch's CPU wheel index (about
#                                 200 MB; the default without an NVIDIA driver), cuda or pypi =
#                                 PyPI's build, which on Linux x86_64 is the CUDA one (several GB;
#                                 the default with nvidia-smi on PATH)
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
#   the virtual environment and the build of the core: python3-venv, python3-pip, python3-dev
#     (Python.h);
#   lcm-gen's Java types and lcm-spy: openjdk-17-jdk-headless (javac) and openjdk-17-jre (the
#     AWT libraries lcm-spy's window needs; the headless packages lack them).
APT_PACKAGES=(
  build-essential pkg-config libeigen3-dev libgtest-dev ffmpeg python-is-python3
  python3-venv python3-pip python3-dev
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
  echo "== apt: installing ${#missing[@]} Debian packages (a few minutes on a fresh machine)"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
else
  echo "== apt: all ${#APT_PACKAGES[@]} Debian packages present"
fi

# The virtual environment. --system-site-packages: ROS's Python modules (rosbag, rospy,
# roslaunch) are Debian packages in /usr/lib/python3/dist-packages; the environment's own
# packages come first on sys.path.
PAS_VENV="${PAS_VENV:-$(pwd)/.venv}"
PAS_PYTHON="${PAS_PYTHON:-/usr/bin/python3}"
[ -x "$PAS_PYTHON" ] || PAS_PYTHON="$(command -v python3)"
if [ ! -x "$PAS_VENV/bin/python" ]; then
  echo "== venv: creating $PAS_VENV from $PAS_PYTHON ($("$PAS_PYTHON" --version))"
  "$PAS_PYTHON" -m venv --system-site-packages "$PAS_VENV"
fi
PIP=("$PAS_VENV/bin/python" -m pip)
"${PIP[@]}" install --progress-bar on --upgrade "pip>=23.1"

# torch first, from the index PAS_TORCH names; then the rest, which finds the pin satisfied.
TORCH_PIN="$(grep -E '^torch==' requirements.txt)"
if [ -z "${PAS_TORCH:-}" ]; then
  if command -v nvidia-smi >/dev/null 2>&1; then PAS_TORCH=cuda; else PAS_TORCH=cpu; fi
fi
case "$PAS_TORCH" in
  cpu)
    echo "== pip: $TORCH_PIN, CPU build (PyTorch's CPU index; PAS_TORCH=cuda for the CUDA build)"
    if ! "${PIP[@]}" install --progress-bar on --timeout 30 --retries 1 \
        --index-url https://download.pytorch.org/whl/cpu "$TORCH_PIN"; then
      echo "PyTorch's CPU index could not be reached: $TORCH_PIN comes from PyPI instead" \
           "(on Linux x86_64 the CUDA build, several GB)" >&2
    fi ;;
  cuda|pypi) echo "== pip: $TORCH_PIN from PyPI (the CUDA build on Linux x86_64)" ;;
  *) echo "PAS_TORCH=$PAS_TORCH: expected cpu, cuda or pypi" >&2; exit 2 ;;
esac
echo "== pip: the Python packages of requirements.txt into $PAS_VENV"
"${PIP[@]}" install --progress-bar on -r requirements.txt
echo "== done: activate the environment with  source ${PAS_VENV}/bin/activate"
