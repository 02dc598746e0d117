#!/usr/bin/env bash
# Set up uavland on a fresh Debian 12 machine: the ROS 1 Debian packages (for the ROS plug), a
# virtual environment with the package and its extras, and a .pth file that lets the venv import
# the Debian ROS packages without shadowing its own (docs/spec.md, section 3). Idempotent.
#   UAVLAND_VENV  where the virtual environment goes (default: .venv in the repository)
#   UAVLAND_NO_ROS=1  skip the Debian ROS packages
#   UAVLAND_NO_GL=1   skip the Debian packages for MuJoCo's headless rendering
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${UAVLAND_VENV:-.venv}
PYTHON=${PYTHON:-python3}

# The same list as uavland.backends.ros.ROS_PACKAGES; the last three are ROS's own debugging tools
# (rostopic, rosservice, rosmsg) and geometry_msgs's .msg files, which rosmsg reads.
ROS_PACKAGES=(python3-rospy python3-rosmaster python3-roslaunch python3-geometry-msgs python3-std-msgs
  python3-std-srvs python3-nav-msgs python3-genpy python3-genmsg ros-std-msgs
  python3-rostopic python3-rosservice ros-geometry-msgs)
# MuJoCo's offscreen renderer without a display (MUJOCO_GL=egl): EGL and Mesa's software
# rasteriser (swrast), what `uavland render` and tests/test_mujoco_render.py use.
GL_PACKAGES=(libegl1 libegl-mesa0 libopengl0 libgl1-mesa-dri)
wanted=()
[[ ${UAVLAND_NO_ROS:-0} == 1 ]] || wanted+=("${ROS_PACKAGES[@]}")
[[ ${UAVLAND_NO_GL:-0} == 1 ]] || wanted+=("${GL_PACKAGES[@]}")
missing=()
for p in "${wanted[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if ((${#missing[@]})); then
  SUDO=$([[ $(id -u) == 0 ]] || echo sudo)
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

[[ -x $VENV/bin/python ]] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e ".[dev,mujoco,onnx,ray,mavlink,tensorboard,sb3]"

# Debian's ROS packages live in the system dist-packages: append it (a .pth line goes to the END
# of sys.path), so the venv's numpy and friends always win.
site=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
if [[ -d /usr/lib/python3/dist-packages && ${UAVLAND_NO_ROS:-0} != 1 ]]; then
  echo /usr/lib/python3/dist-packages > "$site/uavland-ros-debian.pth"
  # mavros_msgs for ROS's tools (docs/ros.md, "ROS's tools"): the generated modules in the venv, and
  # the exports, sourced by the venv's activate script (once) or by hand: . $VENV/ros/env.sh
  mkdir -p "$VENV/ros"
  "$VENV/bin/uavland" ros env --python-dir "$VENV/ros/python" > "$VENV/ros/env.sh"
  grep -qF uavland-ros-env "$VENV/bin/activate" ||
    echo ". \"$(cd "$VENV" && pwd)/ros/env.sh\"  # uavland-ros-env" >> "$VENV/bin/activate"
fi
echo "uavland set up in $VENV"
