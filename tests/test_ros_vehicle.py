"""PX4's offboard rules in the sim-node's vehicle (no ROS master needed: plain Python over the
simulator). The policy node's safety envelope: tests/test_safety.py."""

import numpy as np
import pytest

from uavland.backends.ros import topics

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def make_vehicle():
    from uavland.backends.embedded import SimParams
    from uavland.backends.ros.sim_node import SimVehicle

    def make(**kw):
        return SimVehicle(SimParams(), (0.0, 0.0, 0.0), **kw)

    return make


def stream(vehicle, steps, position=(0.0, 0.0, 3.0)):
    from uavland.backends.ros.sim_node import Setpoint

    for _ in range(steps):
        vehicle.receive_setpoint(Setpoint(np.asarray(position, float), np.zeros(3)))
        vehicle.step()


def test_offboard_refused_without_stream_then_accepted(make_vehicle):
    v = make_vehicle()
    assert v.set_mode(topics.OFFBOARD) == (True, False)  # MAVROS sends it, PX4 refuses it
    assert v.mode == topics.HOLD
    stream(v, 5)  # 0.5 s of stream: not yet enough
    assert v.set_mode(topics.OFFBOARD) == (True, False)
    stream(v, 6)
    assert v.set_mode(topics.OFFBOARD) == (True, True) and v.mode == topics.OFFBOARD
    assert v.arm(True) == (True, topics.MAV_RESULT_ACCEPTED)
    assert v.set_mode("NOT_A_MODE") == (False, False)


def test_offboard_loss_fails_safe_after_com_of_loss_t(make_vehicle):
    for action, mode in (("hold", topics.HOLD), ("land", topics.LAND)):
        v = make_vehicle(offboard_loss=action)
        stream(v, 11)
        v.set_mode(topics.OFFBOARD)
        v.arm(True)
        stream(v, 30)  # climbing towards 3 m
        for _ in range(10):  # setpoints stop: 1.0 s = COM_OF_LOSS_T, still offboard
            v.step()
        assert v.mode == topics.OFFBOARD
        v.step()
        assert v.mode == mode and v.failsafe_events == 1
        assert v.arm(False)[0] is False  # in the air: disarm refused
        height = v.position()[2]
        for _ in range(10):
            v.step()
        if action == "hold":
            assert abs(v.position()[2] - height) < 0.3
        else:
            assert v.position()[2] < height - 0.3


def test_missing_ros_says_what_to_install(monkeypatch):
    import sys

    from uavland.backends.ros import RosUnavailableError, require_ros

    monkeypatch.setitem(sys.modules, "rospy", None)
    with pytest.raises(RosUnavailableError, match="apt-get install python3-rospy") as err:
        require_ros()
    assert "scripts/setup.sh" in str(err.value) and ".pth" in str(err.value)
    from uavland.envs.gym_env import LandingEnv

    with pytest.raises(RosUnavailableError, match="scripts/setup.sh"):
        LandingEnv(backend="ros")
