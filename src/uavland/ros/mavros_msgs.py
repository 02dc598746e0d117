"""MAVROS's message and service classes (``mavros_msgs``, ROS 1), generated at import time.

mavros_msgs is not packaged by Debian. Its classes are generated here with genpy (which is) from
MAVROS's own definition text, copied verbatim from mavlink/mavros ``mavros_msgs/msg/*.msg`` and
``mavros_msgs/srv/*.srv`` (ROS 1, master branch). A ROS 1 connection is accepted only when both
ends agree on the type's MD5 sum, which genmsg computes from the fields and constants of this
text: so the text, not a re-typed approximation of it, is the one source of truth, and
``tests/test_ros_msgs.py`` checks the sums against those of a real MAVROS build.

Use: ``from uavland.ros.mavros_msgs import State, PositionTarget, SetMode, CommandBool``.
"""

from __future__ import annotations

import types

from uavland.ros import require_ros

# mavros_msgs/msg/State.msg
STATE_MSG = """\
# Current autopilot state
#
# Known modes listed here:
# http://wiki.ros.org/mavros/CustomModes
#
# For system_status values
# see https://mavlink.io/en/messages/common.html#MAV_STATE
#

std_msgs/Header header
bool connected
bool armed
bool guided
bool manual_input
string mode
uint8 system_status

string MODE_APM_PLANE_MANUAL = MANUAL
string MODE_APM_PLANE_CIRCLE = CIRCLE
string MODE_APM_PLANE_STABILIZE = STABILIZE
string MODE_APM_PLANE_TRAINING = TRAINING
string MODE_APM_PLANE_ACRO = ACRO
string MODE_APM_PLANE_FBWA = FBWA
string MODE_APM_PLANE_FBWB = FBWB
string MODE_APM_PLANE_CRUISE = CRUISE
string MODE_APM_PLANE_AUTOTUNE = AUTOTUNE
string MODE_APM_PLANE_AUTO = AUTO
string MODE_APM_PLANE_RTL = RTL
string MODE_APM_PLANE_LOITER = LOITER
string MODE_APM_PLANE_LAND = LAND
string MODE_APM_PLANE_GUIDED = GUIDED
string MODE_APM_PLANE_INITIALISING = INITIALISING
string MODE_APM_PLANE_QSTABILIZE = QSTABILIZE
string MODE_APM_PLANE_QHOVER = QHOVER
string MODE_APM_PLANE_QLOITER = QLOITER
string MODE_APM_PLANE_QLAND = QLAND
string MODE_APM_PLANE_QRTL = QRTL

string MODE_APM_COPTER_STABILIZE = STABILIZE
string MODE_APM_COPTER_ACRO = ACRO
string MODE_APM_COPTER_ALT_HOLD = ALT_HOLD
string MODE_APM_COPTER_AUTO = AUTO
string MODE_APM_COPTER_GUIDED = GUIDED
string MODE_APM_COPTER_LOITER = LOITER
string MODE_APM_COPTER_RTL = RTL
string MODE_APM_COPTER_CIRCLE = CIRCLE
string MODE_APM_COPTER_POSITION = POSITION
string MODE_APM_COPTER_LAND = LAND
string MODE_APM_COPTER_OF_LOITER = OF_LOITER
string MODE_APM_COPTER_DRIFT = DRIFT
string MODE_APM_COPTER_SPORT = SPORT
string MODE_APM_COPTER_FLIP = FLIP
string MODE_APM_COPTER_AUTOTUNE = AUTOTUNE
string MODE_APM_COPTER_POSHOLD = POSHOLD
string MODE_APM_COPTER_BRAKE = BRAKE
string MODE_APM_COPTER_THROW = THROW
string MODE_APM_COPTER_AVOID_ADSB = AVOID_ADSB
string MODE_APM_COPTER_GUIDED_NOGPS = GUIDED_NOGPS

string MODE_APM_ROVER_MANUAL = MANUAL
string MODE_APM_ROVER_LEARNING = LEARNING
string MODE_APM_ROVER_STEERING = STEERING
string MODE_APM_ROVER_HOLD = HOLD
string MODE_APM_ROVER_AUTO = AUTO
string MODE_APM_ROVER_RTL = RTL
string MODE_APM_ROVER_GUIDED = GUIDED
string MODE_APM_ROVER_INITIALISING = INITIALISING

string MODE_PX4_MANUAL = MANUAL
string MODE_PX4_ACRO = ACRO
string MODE_PX4_ALTITUDE = ALTCTL
string MODE_PX4_POSITION = POSCTL
string MODE_PX4_OFFBOARD = OFFBOARD
string MODE_PX4_STABILIZED = STABILIZED
string MODE_PX4_RATTITUDE = RATTITUDE
string MODE_PX4_MISSION = AUTO.MISSION
string MODE_PX4_LOITER = AUTO.LOITER
string MODE_PX4_RTL = AUTO.RTL
string MODE_PX4_LAND = AUTO.LAND
string MODE_PX4_RTGS = AUTO.RTGS
string MODE_PX4_READY = AUTO.READY
string MODE_PX4_TAKEOFF = AUTO.TAKEOFF
"""

# mavros_msgs/msg/PositionTarget.msg (tabs before the comments are MAVROS's)
POSITION_TARGET_MSG = """\
# Message for SET_POSITION_TARGET_LOCAL_NED
#
# Some complex system requires all feautures that mavlink
# message provide. See issue #402.

std_msgs/Header header

uint8 coordinate_frame
uint8 FRAME_LOCAL_NED = 1
uint8 FRAME_LOCAL_OFFSET_NED = 7
uint8 FRAME_BODY_NED = 8
uint8 FRAME_BODY_OFFSET_NED = 9

uint16 type_mask
uint16 IGNORE_PX = 1\t# Position ignore flags
uint16 IGNORE_PY = 2
uint16 IGNORE_PZ = 4
uint16 IGNORE_VX = 8\t# Velocity vector ignore flags
uint16 IGNORE_VY = 16
uint16 IGNORE_VZ = 32
uint16 IGNORE_AFX = 64\t# Acceleration/Force vector ignore flags
uint16 IGNORE_AFY = 128
uint16 IGNORE_AFZ = 256
uint16 FORCE = 512\t# Force in af vector flag
uint16 IGNORE_YAW = 1024
uint16 IGNORE_YAW_RATE = 2048

geometry_msgs/Point position
geometry_msgs/Vector3 velocity
geometry_msgs/Vector3 acceleration_or_force
float32 yaw
float32 yaw_rate
"""

# mavros_msgs/srv/SetMode.srv
SET_MODE_SRV = """\
# set FCU mode
#
# Known custom modes listed here:
# http://wiki.ros.org/mavros/CustomModes

# basic modes from MAV_MODE
uint8 MAV_MODE_PREFLIGHT\t\t= 0
uint8 MAV_MODE_STABILIZE_DISARMED\t= 80
uint8 MAV_MODE_STABILIZE_ARMED\t\t= 208
uint8 MAV_MODE_MANUAL_DISARMED\t\t= 64
uint8 MAV_MODE_MANUAL_ARMED\t\t= 192
uint8 MAV_MODE_GUIDED_DISARMED\t\t= 88
uint8 MAV_MODE_GUIDED_ARMED\t\t= 216
uint8 MAV_MODE_AUTO_DISARMED\t\t= 92
uint8 MAV_MODE_AUTO_ARMED\t\t= 220
uint8 MAV_MODE_TEST_DISARMED\t\t= 66
uint8 MAV_MODE_TEST_ARMED\t\t= 194

uint8 base_mode\t\t# filled by MAV_MODE enum value or 0 if custom_mode != ''
string custom_mode\t# string mode representation or integer
---
bool mode_sent\t\t# Mode known/parsed correctly and SET_MODE are sent
"""

# mavros_msgs/srv/CommandBool.srv
COMMAND_BOOL_SRV = """\
# Common type for switch commands

bool value
---
bool success
uint8 result
"""

MESSAGES = {"State": STATE_MSG, "PositionTarget": POSITION_TARGET_MSG}
SERVICES = {"SetMode": SET_MODE_SRV, "CommandBool": COMMAND_BOOL_SRV}
PACKAGE = "mavros_msgs"


def _dependencies():
    """The installed classes of the types MAVROS's definitions refer to (Debian ships them)."""
    from geometry_msgs.msg import Point, Vector3
    from std_msgs.msg import Header

    return [Header, Point, Vector3]


def _generate() -> dict[str, type]:
    """Generate the classes with genpy, exactly as ``catkin_make`` would for mavros_msgs."""
    require_ros()
    import genmsg
    import genmsg.msg_loader
    from genpy.generator import msg_generator, srv_generator

    context = genmsg.MsgContext.create_default()
    for cls in _dependencies():
        spec = genmsg.msg_loader.load_msg_from_string(context, cls._full_text, cls._type)
        context.register(cls._type, spec)
    classes: dict[str, type] = {}

    def load(name: str, code_lines) -> None:
        module = types.ModuleType(f"{__name__}._{name}")
        exec(compile("\n".join(code_lines), f"<genpy {PACKAGE}/{name}>", "exec"), module.__dict__)  # noqa: S102
        for attr in (name, f"{name}Request", f"{name}Response"):
            if attr in module.__dict__:
                cls = module.__dict__[attr]
                cls.__module__ = __name__
                classes[attr] = cls

    for name, text in MESSAGES.items():
        spec = genmsg.msg_loader.load_msg_from_string(context, text, f"{PACKAGE}/{name}")
        context.register(spec.full_name, spec)
        load(name, msg_generator(context, spec, {}))
    for name, text in SERVICES.items():
        spec = genmsg.msg_loader.load_srv_from_string(context, text, f"{PACKAGE}/{name}")
        load(name, srv_generator(context, spec, {}))
    return classes


globals().update(_generate())

__all__ = [  # noqa: F822 (generated above)
    "State", "PositionTarget", "SetMode", "SetModeRequest", "SetModeResponse",
    "CommandBool", "CommandBoolRequest", "CommandBoolResponse",
]  # fmt: skip
