"""The ROS plug end to end, on a private rosmaster (127.0.0.1, free port) started by the tests.

Topics, rates and the offboard handshake of the sim-node; lockstep episodes equal to the embedded
backend's; a policy landing through the policy node; and the faults: a vehicle that stops
publishing, restarts, or publishes NaN or stale poses. Every wait is bounded.
"""

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from ros_fixtures import SimNodeProcess, child_jax_env

from uavland.backends.base import BackendError

pytestmark = pytest.mark.ros
pytest_plugins = ["ros_fixtures"]  # the ros_master and lockstep_sim fixtures

LOCKSTEP = dict(namespace="/uav1/mavros", clock="lockstep")


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Recorder:
    """Latest message and arrival times of one topic."""

    def __init__(self, topic, cls):
        import rospy

        self.times, self.last = [], None
        self.sub = rospy.Subscriber(topic, cls, self._on, queue_size=100)

    def _on(self, msg):
        self.times.append(time.monotonic())
        self.last = msg

    def rate(self, window):
        t = [x for x in self.times if x >= self.times[-1] - window]
        return (len(t) - 1) / (t[-1] - t[0])


def test_realtime_topics_rates_and_offboard_handshake(ros_master):
    import rospy
    from geometry_msgs.msg import PoseStamped, TwistStamped

    from uavland.backends.ros import mavros_msgs, topics
    from uavland.backends.ros.backend import RosBackend

    ns = "/rt/mavros"
    with SimNodeProcess(ros_master, ns, "realtime", "--rate", "50"):
        pose = Recorder(f"{ns}/local_position/pose", PoseStamped)
        velocity = Recorder(f"{ns}/local_position/velocity_local", TwistStamped)
        state = Recorder(f"{ns}/state", mavros_msgs.State)
        wait_for(lambda: len(pose.times) > 60 and state.last is not None, 10, "pose and state")
        published = dict(rospy.get_published_topics())
        assert published[f"{ns}/local_position/pose"] == "geometry_msgs/PoseStamped"
        assert published[f"{ns}/local_position/velocity_local"] == "geometry_msgs/TwistStamped"
        assert published[f"{ns}/state"] == "mavros_msgs/State"
        assert 35 <= pose.rate(1.0) <= 65 and 35 <= velocity.rate(1.0) <= 65  # 50 Hz, on a shared machine
        assert state.last.connected and not state.last.armed

        set_mode = rospy.ServiceProxy(f"{ns}/set_mode", mavros_msgs.SetMode)  # md5 checked on connect
        arming = rospy.ServiceProxy(f"{ns}/cmd/arming", mavros_msgs.CommandBool)
        rospy.wait_for_service(f"{ns}/set_mode", timeout=5)
        # No setpoint stream yet: MAVROS sends the mode, PX4 refuses it.
        assert set_mode(base_mode=0, custom_mode="OFFBOARD").mode_sent
        time.sleep(0.3)
        assert state.last.mode != "OFFBOARD"

        sp = rospy.Publisher(f"{ns}/setpoint_position/local", PoseStamped, queue_size=10)
        streaming = threading.Event()
        streaming.set()

        def stream():
            while streaming.is_set():
                msg = PoseStamped()
                msg.pose.position.z = 2.0
                sp.publish(msg)
                time.sleep(0.05)

        thread = threading.Thread(target=stream, daemon=True)
        thread.start()
        time.sleep(1.3)

        def offboard():  # asked again until accepted, as the backend does: a busy machine may lag
            if state.last.mode == "OFFBOARD":
                return True
            assert set_mode(base_mode=0, custom_mode="OFFBOARD").mode_sent
            time.sleep(0.2)
            return state.last.mode == "OFFBOARD"

        wait_for(offboard, 5, "OFFBOARD")
        assert state.last.mode == "OFFBOARD"
        assert arming(value=True).success
        wait_for(lambda: state.last.armed, 2, "armed")
        wait_for(lambda: pose.last.pose.position.z > 0.5, 5, "take-off")
        # The stream stops: after COM_OF_LOSS_T (1 s) PX4 fails safe to Hold.
        streaming.clear()
        thread.join(1)
        stopped = time.monotonic()
        wait_for(lambda: state.last.mode == topics.HOLD, 3.0, "offboard-loss failsafe")
        assert 0.9 <= time.monotonic() - stopped <= 2.5  # COM_OF_LOSS_T = 1 s, + a state message
        height = pose.last.pose.position.z
        time.sleep(0.5)
        assert abs(pose.last.pose.position.z - height) < 0.5 and state.last.armed  # hovering, not falling
        sp.unregister()

        # The backend re-engages OFFBOARD itself and steps at the paper's 10 Hz of wall clock.
        backend = RosBackend(namespace=ns, clock="realtime")
        try:
            here = topics.vector(pose.last.pose.position)  # a short fly-back, to keep the test short
            backend.reset(here + [0.3, 0.0, 0.2])
            assert state.last.mode == "OFFBOARD"
            t0 = time.monotonic()
            for _ in range(10):
                backend.step(np.array([0.5, 0.0, 0.0]))
            assert 0.95 <= time.monotonic() - t0 <= 1.5  # 10 Hz of wall clock: never faster
            time.sleep(0.5)  # the agent "thinks": the stream goes on (no failsafe), hovering
            backend.read()
            assert state.last.mode == "OFFBOARD"
        finally:
            backend.close()
        for r in (pose, velocity, state):
            r.sub.unregister()


def run_episode(env, start, policy):
    """Fly one episode from ``start`` (a world position, or an int: the seed of a default start)."""
    if isinstance(start, int):
        obs, _ = env.reset(seed=start)
    else:
        obs, _ = env.reset(options={"start": start})
    out = [obs]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            return out


def test_lockstep_episodes_equal_embedded_backend(lockstep_sim):
    from uavland.backends.embedded import EmbeddedBackend
    from uavland.baselines import PDLandingController
    from uavland.envs.gym_env import LandingEnv

    ros = LandingEnv(backend="ros", backend_options=dict(**LOCKSTEP, reset="teleport"))
    ref = LandingEnv(backend=EmbeddedBackend())
    pd = PDLandingController()
    policies = [pd, pd, lambda obs: np.array([0.7, -0.4], np.float32)]  # landings, and a miss
    try:
        for start, policy in zip([[1.5, -2.0, 3.0], 7, [-2.5, 1.0, 3.0]], policies, strict=True):
            a, b = run_episode(ros, start, policy), run_episode(ref, start, policy)
            assert len(a) == len(b) > 10
            np.testing.assert_array_equal(a[0], b[0])
            for (oa, *ra), (ob, *rb) in zip(a[1:], b[1:], strict=True):
                np.testing.assert_array_equal(oa, ob)
                assert ra == rb
        assert a[-1][-1]["touchdown"] and not a[-1][-1]["landed"]
    finally:
        ros.close()


def test_lockstep_reset_flies_back_and_holds(lockstep_sim):
    import rospy
    from rosgraph_msgs.msg import Clock

    from uavland.envs.gym_env import LandingEnv

    clock = []
    sub = rospy.Subscriber("/clock", Clock, lambda m: clock.append(m.clock.to_sec()), queue_size=1000)

    def settled_clock():
        # The lockstep clock moves only while the env steps it, but its last /clock message can
        # reach this subscriber after the step returns (two test processes load the machine).
        n = -1
        deadline = time.monotonic() + 5.0
        while len(clock) != n and time.monotonic() < deadline:
            n = len(clock)
            time.sleep(0.25)
        return clock[-1]

    env = LandingEnv(backend="ros", backend_options=dict(**LOCKSTEP, reset="fly"))
    try:
        start = np.array([1.0, 1.0, 3.0], np.float32)
        run_episode(env, [-1.0, 2.0, 3.0], lambda obs: np.zeros(2, np.float32))
        t_end = settled_clock()
        obs, _ = env.reset(options={"start": start})
        flown = settled_clock() - t_end
        assert flown >= 2.0, "a reset that flies back takes simulated seconds, not a jump"
        position = obs[:3] + np.array(env.task.platform_center)
        assert np.linalg.norm(position - start) <= 0.15 and np.linalg.norm(obs[3:]) <= 0.15
        obs2, *_ = env.step(np.zeros(2, np.float32))
        assert abs(settled_clock() - t_end - flown - 0.1) < 1e-6  # one step = 0.1 s of simulated time
    finally:
        env.close()
        sub.unregister()


def test_platform_pose_from_a_parameter_shifts_the_task_frame(lockstep_sim):
    import rospy
    from geometry_msgs.msg import PoseStamped

    from uavland.backends.ros import topics
    from uavland.envs.gym_env import LandingEnv

    rospy.set_param("/uavland_test/platform", [1.5, -1.0, 1.2])  # platform top centre, local frame
    pose = Recorder("/uav1/mavros/local_position/pose", PoseStamped)
    env = LandingEnv(backend="ros", backend_options=dict(**LOCKSTEP, platform_param="/uavland_test/platform"))
    try:
        obs, _ = env.reset(options={"start": [0.0, 0.0, 3.0]})  # task frame: 2 m above the platform's centre
        np.testing.assert_allclose(obs[:3], [0.0, 0.0, 2.0], atol=0.15)
        local = topics.vector(pose.last.pose.position)
        np.testing.assert_allclose(local, [1.5, -1.0, 3.2], atol=0.15)  # where the vehicle really is
    finally:
        env.close()
        pose.sub.unregister()


def write_pd_policy_file(directory, speed=3.0):
    """A policy file in uavland.policy's format whose actor computes the PD baseline's law
    (tanh((-kp p - kd v) / max_speed), with relu(z) - relu(-z) = z): the file path of the policy
    node, with a policy known to land. None if this uavland has no uavland.policy."""
    try:
        from uavland.policy import FILENAME, FORMAT
    except ImportError:
        return None
    kp, kd = 1.5, 0.3
    law = np.zeros((6, 2), np.float32)
    law[0, 0] = law[1, 1] = -kp / speed
    law[3, 0] = law[4, 1] = -kd / speed
    w1 = np.concatenate([law, -law], axis=1)  # hidden [u, -u]
    w2 = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], np.float32)
    meta = {"format": FORMAT, "algo": "pd-test", "max_horizontal_speed": speed}
    arrays = {
        "layer0.w": w1,
        "layer0.b": np.zeros(4, np.float32),
        "layer1.w": w2,
        "layer1.b": np.zeros(2, np.float32),
    }
    np.savez(directory / FILENAME, **arrays, __meta__=np.frombuffer(json.dumps(meta).encode(), np.uint8))
    return str(directory)


def test_policy_node_refuses_a_start_outside_the_fence_and_a_fast_policy_file(
    ros_master, lockstep_sim, tmp_path, capsys
):
    """Issue 14, items 1 and 3: `--start 25 0 3` flew to x = 24.9 m before tripping; a policy file
    declaring max_horizontal_speed 1000 was flown at 1000 m/s setpoints. Both are refused before
    anything moves (no setpoint reaches the lockstep vehicle: it takes no step)."""
    from geometry_msgs.msg import PoseStamped

    from uavland.cli.main import main

    poses = Recorder("/uav1/mavros/local_position/pose", PoseStamped)
    wait_for(lambda: poses.last is not None, 5.0, "the latched pose")
    before = poses.last.header.stamp
    common = ["ros", "policy-node", "--namespace", "/uav1/mavros", "--clock", "lockstep"]
    assert main([*common, "pd", "--start", "25", "0", "3"]) == 2
    err = capsys.readouterr().err
    assert "start [25.0, 0.0, 3.0] is [25.0, 0.0, 2.0] m from the platform's top centre, outside" in err
    fast = tmp_path / "fast"
    fast.mkdir()
    write_pd_policy_file(fast, speed=1000.0)
    assert main([*common, str(fast), "--start", "1", "0", "2"]) == 2
    err = capsys.readouterr().err
    assert "asks for max_horizontal_speed 1000 m/s, above the operator's max speed 3 m/s" in err
    assert main([*common, str(fast), "--max-speed", "2000", "--fence", "0", "-1", "0", "1", "0", "1"]) == 2
    assert "geofence needs fence_min < fence_max" in capsys.readouterr().err
    time.sleep(0.3)
    assert poses.last.header.stamp == before  # nothing moved
    poses.sub.unregister()


def test_policy_node_lands_and_envelope_hands_back(ros_master, lockstep_sim, tmp_path):
    policy = write_pd_policy_file(tmp_path) or "pd"
    cmd = [sys.executable, "-m", "uavland.cli.main", "ros", "policy-node", policy,
           "--namespace", "/uav1/mavros", "--clock", "lockstep",
           "--start", "2.0", "-1.5", "3.0", "--on-touchdown", "hold"]  # fmt: skip
    env = {**os.environ, **ros_master.env, **child_jax_env(ros_master)}
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    flight = json.loads([line for line in done.stdout.splitlines() if line.startswith("{")][-1])
    assert flight["outcome"] == "touchdown" and flight["landed"] and flight["red_zone"]

    from uavland.backends.ros.backend import RosBackend
    from uavland.backends.ros.policy_node import fly_episode
    from uavland.safety import SafetyEnvelope
    from uavland.task.landing import LandingParams

    backend = RosBackend(**LOCKSTEP)
    try:
        fence = SafetyEnvelope(fence_min=(-3.0, -3.0, -0.5), fence_max=(3.0, 3.0, 4.0))
        away = fly_episode(backend, lambda obs: np.array([1.0, 0.0]), LandingParams(), fence, [1.0, 0.0, 3.0])
        assert away.outcome.startswith("safety: geofence") and away.steps <= 20
        # handed back: in PX4's Hold (confirmed), back to where it was at the trip, and stopped
        assert backend._state[0].mode == "AUTO.LOITER"
        speeds = []
        for _ in range(40):  # lockstep: each setpoint is a step (ignored in Hold)
            backend.hold(backend.read_local()[0])
            speeds.append(float(np.linalg.norm(backend.read()[1])))
        assert speeds[-1] < 0.2
        bad = fly_episode(
            backend, lambda obs: np.array([np.nan, 0.0]), LandingParams(), fence, [0.0, 0.0, 3.0]
        )
        assert bad.outcome.startswith("safety: policy output")
    finally:
        backend.close()


def test_training_through_ros_then_vehicle_loss_saves_checkpoint_and_resumes(ros_master, tmp_path):
    """`uavland train --backend ros`: the agents' general path trains through ROS; when the vehicle stops
    publishing, training saves its checkpoint and exits non-zero with the reason, in bounded time;
    `uavland train --resume DIR` goes on from that checkpoint once the vehicle is back."""
    pytest.importorskip("uavland.agents.general")
    import queue

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "uavland.cli.main", "train", "--backend", "ros", "--out", str(out),
           "--backend-option", "namespace=/uav3/mavros", "--backend-option", "clock=lockstep",
           "--backend-option", "timeout=3.0", "--algo", "ddpg", "--episodes", "16",
           "--set", "warmup_episodes=4", "--set", "updates_per_transition=1",
           "--set", "buffer_size=2000"]  # fmt: skip
    env = {**os.environ, **ros_master.env, **child_jax_env(ros_master)}
    with SimNodeProcess(ros_master, "/uav3/mavros", "lockstep") as sim:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
        try:
            episodes = []
            deadline = time.monotonic() + 150
            while len(episodes) < 6 and time.monotonic() < deadline:  # warm-up, then learning episodes
                try:
                    line = lines.get(timeout=1.0)
                except queue.Empty:
                    assert proc.poll() is None, proc.stderr.read()
                    continue
                if line.startswith("{"):
                    episodes.append(json.loads(line))
            assert len(episodes) == 6 and all(1 <= e["length"] <= 40 for e in episodes)
            sim.kill()  # the vehicle stops publishing during training
            t0 = time.monotonic()
            rc = proc.wait(timeout=60)
            assert time.monotonic() - t0 <= 15.0  # timeout (3 s) + saving, never a hang
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    err = proc.stderr.read()
    assert rc == 4, err
    assert "stopped after" in err and "no /uav3/mavros/local_position/pose" in err
    from uavland.policy import load_policy

    action = load_policy(out)(np.array([1.0, 0.0, 2.0, 0.0, 0.0, 0.0], np.float32))
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)
    from uavland.agents import checkpoint

    _, meta = checkpoint.read_npz(out / "checkpoint.npz")
    done = meta["episodes_done"]
    assert done >= 6 and f"stopped after {done} episodes" in err
    logged = [json.loads(x)["episode"] for x in (out / "episodes.jsonl").read_text().splitlines()]
    assert logged == list(range(1, done + 1))  # the log matches the checkpoint

    resume = [sys.executable, "-m", "uavland.cli.main", "train", "--resume", str(out), "--no-progress"]
    with SimNodeProcess(ros_master, "/uav3/mavros", "lockstep"):  # the vehicle is back
        again = subprocess.run(resume, env=env, capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stderr
    logged = [json.loads(x)["episode"] for x in (out / "episodes.jsonl").read_text().splitlines()]
    assert logged == list(range(1, 17))  # episodes done+1..16 flown after the restart, none twice
    assert checkpoint.read_npz(out / "checkpoint.npz")[1]["episodes_done"] == 16


def test_two_vehicles_at_once_then_one_stops_and_restarts(ros_master, lockstep_sim):
    from uavland.backends.embedded import EmbeddedBackend
    from uavland.baselines import PDLandingController
    from uavland.envs.gym_env import LandingEnv

    ns = "/uav2/mavros"
    sim = SimNodeProcess(ros_master, ns, "lockstep").start()
    env = LandingEnv(backend="ros", backend_options=dict(namespace=ns, clock="lockstep", timeout=1.0))
    try:
        # Two vehicles fly at once from two threads of one process: each one's episode is its own,
        # exactly the embedded simulator's.
        pd, starts = PDLandingController(), {"/uav1/mavros": [1.0, 2.0, 3.0], ns: [-2.0, -1.0, 3.0]}
        teleport = dict(clock="lockstep", reset="teleport")
        envs = {n: LandingEnv(backend="ros", backend_options=dict(namespace=n, **teleport)) for n in starts}
        flown = {}
        threads = [threading.Thread(target=lambda n=n: flown.update({n: run_episode(envs[n], starts[n], pd)}))
                   for n in starts]  # fmt: skip
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        for n, e in envs.items():
            e.close()
            expected = run_episode(LandingEnv(backend=EmbeddedBackend()), starts[n], pd)
            assert len(flown[n]) == len(expected)
            for got, want in zip(flown[n][1:], expected[1:], strict=True):
                np.testing.assert_array_equal(got[0], want[0])

        env.reset(options={"start": [0.0, 1.0, 3.0]})
        env.step(np.zeros(2, np.float32))
        sim.kill()  # the vehicle stops publishing mid-episode
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="no /uav2/mavros/local_position/pose"):
            env.step(np.zeros(2, np.float32))
        assert time.monotonic() - t0 <= 1.5  # timeout (1 s) + margin: never hangs
        sim.start()  # a new vehicle, stamps from zero, on the ground: picked up at the next reset
        obs, _ = env.reset(options={"start": [0.0, 1.0, 3.0]})
        assert abs(obs[2] - 2.0) <= 0.15
        obs, *_ = env.step(np.zeros(2, np.float32))
        assert np.all(np.isfinite(obs))
    finally:
        env.close()
        sim.stop()


def test_nan_and_stale_poses_are_rejected(ros_master):
    import rospy
    from geometry_msgs.msg import PoseStamped, TwistStamped

    from uavland.backends.ros import mavros_msgs
    from uavland.backends.ros.backend import RosBackend

    ns = "/fake/mavros"
    pub_pose = rospy.Publisher(f"{ns}/local_position/pose", PoseStamped, queue_size=10, latch=True)
    pub_vel = rospy.Publisher(f"{ns}/local_position/velocity_local", TwistStamped, queue_size=10, latch=True)
    pub_state = rospy.Publisher(f"{ns}/state", mavros_msgs.State, queue_size=10, latch=True)
    pub_state.publish(mavros_msgs.State(connected=True, mode="AUTO.LOITER"))
    pub_vel.publish(TwistStamped())
    nan = PoseStamped()
    nan.pose.position.x = float("nan")
    pub_pose.publish(nan)
    backend = RosBackend(namespace=ns, clock="realtime", timeout=1.0, stale_after=0.3)
    try:
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="rejected poses: 1 non-finite"):
            backend.connect()
        assert time.monotonic() - t0 <= 1.5
        good = PoseStamped()
        good.pose.position.z = 2.0
        pub_pose.publish(good)
        pub_vel.publish(TwistStamped())
        backend.connect()
        backend.read()  # fresh
        time.sleep(0.4)  # then the vehicle falls silent: its last pose goes stale
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="fresh"):
            backend.read()
        assert time.monotonic() - t0 <= 1.5
    finally:
        backend.close()
        for p in (pub_pose, pub_vel, pub_state):
            p.unregister()
