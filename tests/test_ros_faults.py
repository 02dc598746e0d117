"""Issue 14's faults of the ROS plug, each against its bound, on private rosmasters (127.0.0.1,
free ports): a hand-back that holds (realtime, Ctrl-C included), a dead vehicle reported within
``timeout`` + one step, a dead rosmaster, a foreign setpoint publisher, lockstep runs independent
of what the sim-node flew before."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from ros_fixtures import SimNodeProcess, child_jax_env

from uavland.backends.base import BackendError

pytestmark = pytest.mark.ros
pytest_plugins = ["ros_fixtures"]

LOCKSTEP = dict(namespace="/uav1/mavros", clock="lockstep")


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Latest:
    def __init__(self, topic, cls):
        import rospy

        self.last = None
        self.sub = rospy.Subscriber(topic, cls, self._on, queue_size=10)

    def _on(self, msg):
        self.last = msg


def episode(env, start, policy):
    obs, _ = env.reset(**({"seed": start} if isinstance(start, int) else {"options": {"start": start}}))
    out = [obs]
    while True:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        out += [obs, np.float32(reward)]
        if terminated or truncated:
            return np.concatenate([np.ravel(x) for x in out])


def test_lockstep_runs_do_not_depend_on_what_the_sim_node_flew_before(lockstep_sim):
    """Item 10: with the fly-back reset two uninterrupted runs differed unless the sim-node was
    restarted. Lockstep now teleports by default: the same seeds give the same episodes, bit for bit."""
    from uavland.envs.gym_env import LandingEnv

    def pd(obs):
        return np.clip(-0.5 * obs[:2] - 0.2 * obs[3:5], -1, 1).astype(np.float32)

    env = LandingEnv(backend="ros", backend_options=LOCKSTEP)
    try:
        first = [episode(env, seed, pd) for seed in (0, 1)]
        episode(env, [2.5, -2.0, 3.5], lambda obs: np.array([1.0, -1.0], np.float32))  # something else
        second = [episode(env, seed, pd) for seed in (0, 1)]
    finally:
        env.close()
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


def test_lockstep_foreign_setpoint_publisher_neither_steps_nor_goes_unnoticed(ros_master, lockstep_sim):
    """Item 4: a foreign publisher on the setpoint topic advanced the lockstep simulation (each
    message a step). Its messages now take no step while the backend flies, and the backend fails
    naming it (within PUBLISHERS_PERIOD, and at every reset)."""
    from geometry_msgs.msg import PoseStamped

    from uavland.envs.gym_env import LandingEnv

    pose = Latest("/uav1/mavros/local_position/pose", PoseStamped)
    intruder_code = textwrap.dedent("""
        import rospy
        from geometry_msgs.msg import TwistStamped
        rospy.init_node("intruder")
        pub = rospy.Publisher("/uav1/mavros/setpoint_velocity/cmd_vel", TwistStamped, queue_size=10)
        rate = rospy.Rate(20)
        while not rospy.is_shutdown():
            pub.publish(TwistStamped())
            rate.sleep()
    """)
    env = LandingEnv(backend="ros", backend_options=LOCKSTEP)
    intruder = None
    try:
        env.reset(options={"start": [0.0, 0.0, 3.0]})
        env.step(np.zeros(2, np.float32))  # this backend flies the vehicle
        wait_for(lambda: pose.last is not None, 5, "a pose")
        before = pose.last.header.stamp
        env_vars = {**os.environ, **ros_master.env}
        intruder = subprocess.Popen([sys.executable, "-c", intruder_code], env=env_vars)
        wait_for(lambda: env.backend._foreign is not None, 20, "the backend to notice the intruder")
        assert "/intruder on /uav1/mavros/setpoint_velocity/cmd_vel" in env.backend._foreign
        time.sleep(0.5)  # 10 more intruder messages
        assert pose.last.header.stamp == before  # none of them was a step
        with pytest.raises(BackendError, match="another node publishes setpoints to it: /intruder"):
            env.step(np.zeros(2, np.float32))
        with pytest.raises(BackendError, match="/intruder"):
            env.reset(options={"start": [0.0, 0.0, 3.0]})
        intruder.send_signal(signal.SIGINT)
        intruder.wait(10)
        env.reset(options={"start": [0.0, 0.0, 3.0]})  # gone: the vehicle is this backend's again
        env.step(np.zeros(2, np.float32))
    finally:
        if intruder is not None and intruder.poll() is None:
            intruder.kill()
            intruder.wait(10)
        env.close()
        pose.sub.unregister()


@pytest.fixture(scope="module")
def realtime_sim(ros_master):
    with SimNodeProcess(ros_master, "/rt/mavros", "realtime") as sim:
        yield sim


def test_realtime_hand_back_holds_instead_of_flying_the_last_velocity(ros_master, realtime_sim):
    """Item 2: on a trip the stream was closed at once and the vehicle flew its last velocity until
    PX4's offboard-loss timeout (1.4 m sideways, 1 m down). Now it holds, in a confirmed Hold."""
    from geometry_msgs.msg import PoseStamped

    from uavland.backends.ros import mavros_msgs, topics
    from uavland.backends.ros.backend import RosBackend
    from uavland.backends.ros.policy_node import fly_episode
    from uavland.safety import SafetyEnvelope
    from uavland.task.landing import LandingParams

    state = Latest("/rt/mavros/state", mavros_msgs.State)
    pose = Latest("/rt/mavros/local_position/pose", PoseStamped)
    backend = RosBackend(namespace="/rt/mavros", clock="realtime")
    fence = SafetyEnvelope(fence_min=(-1.0, -1.0, -1.5), fence_max=(1.0, 1.0, 4.0))
    try:
        flight = fly_episode(
            backend, lambda obs: np.array([1.0, 0.5]), LandingParams(), fence, [0.0, 0.0, 2.0]
        )
        assert flight.outcome.startswith("safety: geofence"), flight.outcome
    finally:
        backend.close()  # the stream stops at once, as the policy node does after a hand-back
    stopped = time.monotonic()
    assert state.last.mode == topics.HOLD  # confirmed before fly_episode returned
    here = topics.vector(pose.last.pose.position)
    track = []
    while time.monotonic() - stopped < 4.0:  # beyond COM_OF_LOSS_T (1 s): a last velocity would fly on
        track.append(topics.vector(pose.last.pose.position) - here)
        time.sleep(0.05)
    track = np.array(track)
    # It brakes (from ~3 m/s) and comes back to where it was handed back; the last velocity
    # (3.4 m/s sideways, 0.8 m/s down) flown for 1 s would have left it > 3 m away, 0.8 m lower.
    assert np.max(np.abs(track[:, 2])) < 0.3, track[:, 2].max()
    assert np.linalg.norm(track[-1]) < 0.5, f"{track[-1]} from the hand-back position after 4 s"
    assert state.last.mode == topics.HOLD and state.last.armed


def test_policy_node_ctrl_c_hands_back_to_a_hold(ros_master, realtime_sim):
    """Item 2: Ctrl-C must hand back too, never leave a last velocity flying."""
    from geometry_msgs.msg import PoseStamped

    from uavland.backends.ros import mavros_msgs, topics

    state = Latest("/rt/mavros/state", mavros_msgs.State)
    pose = Latest("/rt/mavros/local_position/pose", PoseStamped)
    cmd = [sys.executable, "-m", "uavland.cli.main", "ros", "policy-node", "pd", "--namespace", "/rt/mavros",
           "--start", "0.5", "0.5", "2.5", "--episodes", "3"]  # fmt: skip
    env = {**os.environ, **ros_master.env, **child_jax_env(ros_master)}
    node = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        wait_for(lambda: state.last is not None and state.last.mode == topics.OFFBOARD, 60, "OFFBOARD")
        time.sleep(2.0)  # flying: to the start, or the policy
        node.send_signal(signal.SIGINT)
        out, _ = node.communicate(timeout=30)
    finally:
        if node.poll() is None:
            node.kill()
            node.wait(10)
    assert node.returncode == 130, out
    assert "interrupted: handing back to a hold" in out
    assert state.last.mode in (topics.HOLD, topics.LAND), state.last.mode
    here = topics.vector(pose.last.pose.position)
    time.sleep(3.0)  # holding (braked where it was), or landing straight down
    assert np.linalg.norm(topics.vector(pose.last.pose.position)[:2] - here[:2]) < 0.5


def test_realtime_dead_vehicle_is_reported_within_timeout_plus_one_step(ros_master):
    """Item 6: the realtime dead-vehicle error came 2.5 s after the vehicle fell silent; docs/ros.md
    says timeout (2 s) + one 0.1 s step."""
    from uavland.backends.ros.backend import CONTROL_DT, RosBackend

    sim = SimNodeProcess(ros_master, "/dead/mavros", "realtime").start()
    backend = RosBackend(namespace="/dead/mavros", clock="realtime")
    try:
        backend.reset([0.0, 0.0, 0.6])
        for _ in range(5):
            backend.step(np.zeros(3))
        sim.kill()
        killed = time.monotonic()
        with pytest.raises(BackendError, match="local_position/pose"):
            for _ in range(100):
                backend.step(np.zeros(3))
        elapsed = time.monotonic() - killed
        assert elapsed <= backend.timeout + CONTROL_DT + 0.1, f"{elapsed:.2f} s"
    finally:
        backend.close()
        sim.stop()


MASTER_LOSS_CHILD = """
import sys, time
import numpy as np
from uavland.backends.base import BackendError
from uavland.envs.gym_env import LandingEnv
env = LandingEnv(backend="ros", backend_options={"namespace": "/m2/mavros", "clock": "lockstep"})
deadline = time.monotonic() + 60
episode = 0
try:
    while time.monotonic() < deadline:
        env.reset(seed=episode)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
            done = terminated or truncated
        episode += 1
        print("episode", episode, flush=True)
    print("NO ERROR", flush=True)
except BackendError as err:
    print("ERROR", time.monotonic(), err, flush=True)
"""


def test_rosmaster_killed_mid_run_is_an_error_within_the_vehicle_bound(ros_master, tmp_path):
    """Item 5: with the rosmaster killed the env carried on for three more episodes without a word."""
    from uavland.backends.ros.master import RosMaster

    master = RosMaster().start()
    sim = SimNodeProcess(master, "/m2/mavros", "lockstep")
    child = None
    try:
        sim.start()
        env = {**os.environ, **master.env, **child_jax_env(ros_master)}
        child = subprocess.Popen([sys.executable, "-c", MASTER_LOSS_CHILD], env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True)  # fmt: skip
        line = child.stdout.readline()
        while line and not line.startswith("episode"):
            line = child.stdout.readline()
        assert line.startswith("episode"), line
        master.process.kill()
        master.process.wait(10)
        killed = time.monotonic()
        out, _ = child.communicate(timeout=30)
        error = [x for x in out.splitlines() if x.startswith("ERROR")]
        assert error, out
        assert "the ROS master at ROS_MASTER_URI=" in error[0] and "stopped answering" in error[0]
        elapsed = float(error[0].split()[1]) - killed
        assert elapsed <= 2.0 + 0.1, f"{elapsed:.2f} s"  # RosBackend's timeout + one step
    finally:
        if child is not None and child.poll() is None:
            child.kill()
            child.wait(10)
        sim.stop()
        master.stop()
