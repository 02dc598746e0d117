"""uavland/MovingPlatform-v0 through ROS (issue 13): the sim-node moves a platform and publishes its
pose; the env observes the vehicle relative to that pose at every step and lands on it. On the
session's private rosmaster (ros_fixtures); one lockstep sim-node of its own."""

import math
import time

import numpy as np
import pytest
from ros_fixtures import SimNodeProcess

pytestmark = pytest.mark.ros
pytest_plugins = ["ros_fixtures"]  # the ros_master fixture

NS = "/uav5/mavros"
PLATFORM_TOPIC = "/uav5/uavland_sim/platform"
SPEED, HEADING = 0.8, 0.5  # m/s, rad: the sim-node's straight line


@pytest.fixture(scope="module")
def moving_sim(ros_master):
    args = (
        "--platform-trajectory",
        "line",
        "--platform-speed",
        str(SPEED),
        "--platform-heading",
        str(HEADING),
    )
    with SimNodeProcess(ros_master, NS, "lockstep", *args) as sim:
        yield sim


class ByStamp:
    """Every message of one topic, by its header stamp (ns)."""

    def __init__(self, topic, cls):
        import rospy

        self.messages = {}
        self.sub = rospy.Subscriber(topic, cls, self._on, queue_size=1000)

    def _on(self, msg):
        self.messages[msg.header.stamp.to_nsec()] = msg


def test_observation_is_relative_to_the_published_moving_pose_and_the_tracking_baseline_lands(moving_sim):
    import gymnasium as gym
    from geometry_msgs.msg import PoseStamped, TwistStamped

    import uavland  # noqa: F401 (registers the envs)
    from uavland.backends.ros import topics
    from uavland.backends.ros.moving import MovingPlatformRosBackend
    from uavland.baselines import TrackingController

    deck, pose = ByStamp(PLATFORM_TOPIC, PoseStamped), ByStamp(f"{NS}/local_position/pose", PoseStamped)
    velocity = ByStamp(f"{NS}/local_position/velocity_local", TwistStamped)
    options = {"namespace": NS, "clock": "lockstep", "platform_topic": PLATFORM_TOPIC}
    env = gym.make("uavland/MovingPlatform-v0", backend="ros", backend_options=options)
    backend = env.unwrapped.backend
    assert isinstance(backend, MovingPlatformRosBackend)
    try:
        obs, _ = env.reset(options={"start": [0.5, -0.5, 3.0]})
        seen, stamps, policy = [obs], [backend._pose[1]], TrackingController()
        while True:
            action = np.asarray(policy(obs, env.unwrapped.platform_velocity), np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            seen.append(obs)
            stamps.append(backend._pose[1])  # the vehicle pose this observation was made from
            if terminated or truncated:
                break
        assert info["landed"] and info["red_zone"], info
        assert np.all(np.diff(stamps) == 100_000_000)  # one 0.1 s lockstep step each
        offset = backend.offset
        deck_velocity = SPEED * np.array([math.cos(HEADING), math.sin(HEADING), 0.0])
        decks = []
        for obs, stamp in zip(seen, stamps, strict=True):
            for recorder in (deck, pose, velocity):  # our own subscriptions may lag the backend's a little
                deadline = 200
                while stamp not in recorder.messages and deadline:
                    deadline -= 1
                    time.sleep(0.01)
            vehicle = topics.vector(pose.messages[stamp].pose.position)
            platform = topics.vector(deck.messages[stamp].pose.position)
            decks.append(platform)
            np.testing.assert_allclose(obs[:3], (vehicle - offset) - (platform - offset), atol=1e-4)
            own = topics.vector(velocity.messages[stamp].twist.linear)
            np.testing.assert_allclose(obs[3:], own - deck_velocity, atol=1e-3)
        moved = np.linalg.norm(decks[-1] - decks[0])
        assert moved == pytest.approx(SPEED * 0.1 * (len(seen) - 1), abs=1e-3)  # the pose changed every step
        assert offset[2] == 0.0  # the deck's height is read each step, not shifted at reset
    finally:
        env.close()
        for recorder in (deck, pose, velocity):
            recorder.sub.unregister()


def test_a_moving_platform_over_ros_needs_its_topic():
    from uavland.backends.ros.moving import MovingPlatformRosBackend

    with pytest.raises(ValueError, match="needs platform_topic"):
        MovingPlatformRosBackend(namespace=NS, clock="lockstep")
    with pytest.raises(ValueError, match="still platform"):
        MovingPlatformRosBackend(platform_topic=PLATFORM_TOPIC, platform=[0, 0, 1])
