"""The ROS plug (docs/spec.md, section 3): the landing task over ROS 1 / MAVROS, as in the paper's ROS-RL.

- ``mavros_msgs``: MAVROS's message and service classes, generated with genpy from MAVROS's own
  definitions (same fields, constants and MD5 sums), so a real MAVROS interoperates; the
  definitions are a catkin package in ``share/mavros_msgs`` that ROS's tools find after
  ``uavland ros env``.
- ``backend``: ``RosBackend``, the landing task's ``Backend`` over MAVROS topics and services
  (``LandingEnv(backend="ros")``), in real time or lockstep.
- ``sim_node``: the embedded simulator served as a MAVROS-like ROS node (``uavland ros sim-node``).
- ``policy_node``: a trained policy flown against any MAVROS vehicle, inside a safety envelope.
- ``master``: start and stop a private rosmaster on a free loopback port (tests, benchmarks).

It sits beside the MAVLink plug (``uavland.backends.mavlink``), as the README's "Layout" says.

ROS 1 comes from Debian's packages (``scripts/setup.sh``); everything here imports it through
``require_ros()`` so that a missing installation says what to install.
"""

from __future__ import annotations

import importlib

#: The Debian packages the ROS plug needs (scripts/setup.sh installs them); the last three are
#: ROS's own tools (rostopic, rosservice, rosmsg) and geometry_msgs's .msg files, for debugging.
ROS_PACKAGES = (
    "python3-rospy python3-rosmaster python3-roslaunch python3-geometry-msgs python3-std-msgs "
    "python3-std-srvs python3-nav-msgs python3-genpy python3-genmsg ros-std-msgs "
    "python3-rostopic python3-rosservice ros-geometry-msgs"
)
DEBIAN_SITE = "/usr/lib/python3/dist-packages"


class RosUnavailableError(ImportError):
    """ROS 1's Python packages cannot be imported."""


def require_ros():
    """Import and return ``rospy``, or raise an error that says what to install."""
    try:
        return importlib.import_module("rospy")
    except ImportError as err:
        raise RosUnavailableError(
            f"the ROS plug needs ROS 1's Python packages, which are not importable ({err}). "
            f"Install them with scripts/setup.sh, or by hand: `sudo apt-get install {ROS_PACKAGES}`, "
            f"then let this Python see them (appended, never in front, so the venv's numpy wins): "
            f"`echo {DEBIAN_SITE} > $(python -c 'import sysconfig; print(sysconfig.get_paths()"
            f'["purelib"])\')/uavland-ros-debian.pth`'
        ) from err
