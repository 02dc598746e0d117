"""MAVROS's topic and service names, and conversions between its messages and numpy (docs/spec.md, section 3).

One place for the names, so that the backend, the policy node and the sim-node cannot disagree.
All names are relative to the MAVROS namespace (``/mavros`` by default; ``/uav1/mavros`` for
one of several vehicles). Frames are MAVROS's: world ENU, body FLU.
"""

from __future__ import annotations

import re

import numpy as np

# PX4's modes by MAVROS's names, and MAV_RESULT: one table for both plugs (re-exported here).
from uavland.backends.px4_modes import (  # noqa: F401
    HOLD,
    LAND,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    OFFBOARD,
)

POSE = "local_position/pose"  # geometry_msgs/PoseStamped
VELOCITY = "local_position/velocity_local"  # geometry_msgs/TwistStamped, ENU
STATE = "state"  # mavros_msgs/State
CMD_VEL = "setpoint_velocity/cmd_vel"  # geometry_msgs/TwistStamped, ENU
SETPOINT_POSITION = "setpoint_position/local"  # geometry_msgs/PoseStamped, ENU
SETPOINT_RAW = "setpoint_raw/local"  # mavros_msgs/PositionTarget
SET_MODE = "set_mode"  # mavros_msgs/SetMode
ARMING = "cmd/arming"  # mavros_msgs/CommandBool
CLOCK = "/clock"  # rosgraph_msgs/Clock, lockstep only

#: Not MAVROS: the sim-node's own namespace (beside MAVROS's, e.g. /uav1/uavland_sim).
SIM_NAMESPACE = "uavland_sim"
SIM_CLOCK_PARAM = "clock"  # "realtime" or "lockstep", set by the sim-node
SIM_TELEPORT = "teleport"  # std_srvs/Trigger, test-only (docs/ros.md)
SIM_PLATFORM = "platform"  # geometry_msgs/PoseStamped: the moving deck (``sim-node --platform-trajectory``)

MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4

CLOCKS = ("realtime", "lockstep")

_NAME = re.compile(r"^(/[A-Za-z][A-Za-z0-9_]*)+$")


def check_namespace(namespace: str) -> str:
    """``namespace`` without a trailing slash, or a clear error."""
    ns = namespace.rstrip("/")
    if not _NAME.match(ns):
        raise ValueError(
            f"namespace must be an absolute ROS name like '/mavros' or '/uav1/mavros', got {namespace!r}"
        )
    return ns


def check_clock(clock: str) -> str:
    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {list(CLOCKS)}, got {clock!r}")
    return clock


def name(namespace: str, relative: str) -> str:
    return f"{namespace}/{relative}"


def sim_name(namespace: str, relative: str) -> str:
    """``/uav1/mavros`` -> ``/uav1/uavland_sim/<relative>``."""
    parent = namespace.rsplit("/", 1)[0]
    return f"{parent}/{SIM_NAMESPACE}/{relative}"


def stamp(time_ns: int):
    import rospy

    return rospy.Time(time_ns // 1_000_000_000, time_ns % 1_000_000_000)


def stamp_ns(stamp) -> int:
    return stamp.secs * 1_000_000_000 + stamp.nsecs


def vector(msg) -> np.ndarray:
    """A geometry_msgs Point or Vector3 as float64 (MAVROS's precision; the simulator's float32
    values pass through float64 unchanged)."""
    return np.array([msg.x, msg.y, msg.z], dtype=np.float64)


def set_vector(msg, values) -> None:
    msg.x, msg.y, msg.z = (float(v) for v in values)
