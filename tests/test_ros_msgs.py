"""mavros_msgs as generated here must be MAVROS's own: same fields, constants and MD5 sums.

The reference sums are those of a real ROS 1 MAVROS build (mavros_msgs 1.x, e.g. as reported by
`rosmsg md5 mavros_msgs/State`, and in generated code of other client libraries): a ROS 1
connection is refused when the sums differ, so they are the interoperability contract.
"""

import io

import pytest

pytestmark = pytest.mark.ros

MAVROS_MD5 = {
    "State": "65cd0a9fff993b062b91e354554ec7e9",
    "PositionTarget": "dedb0081aaf8cb20209737746bb49117",
    "SetMode": "e4f18fa93379f9ff1780d270ce110203",
    "SetModeRequest": "d770431847cad3a8f50a81ec70ddf0e2",
    "SetModeResponse": "a70bfe6329ecf8f8d858daa6f3db7655",
    "CommandBool": "e09abbb4e5bae6b558e5010966eb6e9e",
    "CommandBoolRequest": "e431d687bf4b2c65fbd94b12ae0cb5d9",
    "CommandBoolResponse": "1cd894375e4e3d2861d2222772894fdb",
}


@pytest.fixture(scope="module")
def msgs():
    from uavland.backends.ros import mavros_msgs

    return mavros_msgs


@pytest.mark.parametrize("name", sorted(MAVROS_MD5))
def test_md5_sums_equal_mavros(msgs, name):
    cls = getattr(msgs, name)
    assert cls._md5sum == MAVROS_MD5[name]
    assert cls._type == f"mavros_msgs/{name}"


def test_fields_and_constants(msgs):
    assert msgs.State.__slots__ == [
        "header",
        "connected",
        "armed",
        "guided",
        "manual_input",
        "mode",
        "system_status",
    ]
    assert msgs.State._slot_types[-1] == "uint8"
    assert (msgs.State.MODE_PX4_OFFBOARD, msgs.State.MODE_PX4_LOITER, msgs.State.MODE_PX4_LAND) == (
        "OFFBOARD", "AUTO.LOITER", "AUTO.LAND",
    )  # fmt: skip
    assert msgs.PositionTarget.__slots__ == [
        "header", "coordinate_frame", "type_mask", "position", "velocity", "acceleration_or_force",
        "yaw", "yaw_rate",
    ]  # fmt: skip
    pt = msgs.PositionTarget
    assert (pt.FRAME_LOCAL_NED, pt.FRAME_BODY_OFFSET_NED, pt.IGNORE_PX, pt.FORCE, pt.IGNORE_YAW_RATE) == (
        1,
        9,
        1,
        512,
        2048,
    )
    req = msgs.SetModeRequest
    assert (req.MAV_MODE_PREFLIGHT, req.MAV_MODE_GUIDED_ARMED, req.MAV_MODE_TEST_ARMED) == (0, 216, 194)
    assert req.__slots__ == ["base_mode", "custom_mode"] and msgs.SetModeResponse.__slots__ == ["mode_sent"]
    assert msgs.CommandBoolResponse.__slots__ == ["success", "result"]
    assert msgs.SetMode._request_class is msgs.SetModeRequest


def test_serialization_round_trip(msgs):
    state = msgs.State(connected=True, armed=True, guided=True, mode="OFFBOARD", system_status=4)
    buffer = io.BytesIO()
    state.serialize(buffer)
    back = msgs.State().deserialize(buffer.getvalue())
    assert (back.connected, back.armed, back.mode, back.system_status) == (True, True, "OFFBOARD", 4)


def test_debian_ros_packages_do_not_shadow_the_venv():
    """scripts/setup.sh appends Debian's dist-packages with a .pth: ROS imports, the venv's numpy wins."""
    import sys

    import numpy
    import rospy

    from uavland.backends.ros import DEBIAN_SITE

    assert rospy.__file__.startswith(DEBIAN_SITE)
    assert not numpy.__file__.startswith(DEBIAN_SITE)
    venv_site = next(i for i, p in enumerate(sys.path) if p.endswith("site-packages") and sys.prefix in p)
    assert sys.path.index(DEBIAN_SITE) > venv_site
