"""The MAVLink plug: frames and PX4's encodings, the sim-node flown by MAVSDK (a client not
written here), the landing task through ``backend="mavlink"``, and bad input and faults, each
against its bound. Everything binds 127.0.0.1 on free ports."""

from __future__ import annotations

import math
import socket
import struct
import threading
import time

import numpy as np
import pytest

pymavlink = pytest.importorskip("pymavlink", reason="the mavlink extra: pip install -e '.[mavlink]'")

from uavland.backends.base import BackendError  # noqa: E402
from uavland.backends.mavlink import protocol  # noqa: E402
from uavland.backends.px4_modes import HOLD, LAND, OFFBOARD, custom_mode, mode_from_custom_mode  # noqa: E402

mavlink = protocol.require_pymavlink()
SPEED = 2.0  # the sim-nodes' speed factor where real time is not the point


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"not within {timeout} s: {what}")


def make_node(speed_factor: float, gcs: bool = False):
    from uavland.backends.mavlink.sim_node import MavlinkSimNode

    port, gcs_port = free_port(), free_port()
    node = MavlinkSimNode(port=port, local_port=0, gcs_port=gcs_port if gcs else None, gcs_local_port=0,
                          speed_factor=speed_factor, log=lambda text: None).start()  # fmt: skip
    return node, port, gcs_port


@pytest.fixture(scope="module")
def realtime_node():
    node, port, _ = make_node(1.0)
    yield node, port
    node.close()


@pytest.fixture(scope="module")
def fast_node():
    """Twice real time, with a ground-station link (the "pilot"). Not faster: the node shares this
    process, and a client starved for COM_OF_LOSS_T / speed_factor s of wall time (0.5 s here)
    loses OFFBOARD, as it would on PX4 SITL at that speed factor."""
    node, port, gcs_port = make_node(SPEED, gcs=True)
    yield node, port, gcs_port
    node.close()


class Client:
    """A raw pymavlink endpoint on a free port that the node's link sends to."""

    def __init__(self, port: int, system: int = 255, component: int = 190):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.1)
        self.mav = mavlink.MAVLink(None, system, component)
        self.node_address = None

    def receive(self, kind: str, timeout: float = 2.0, where=lambda m: True):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                data, address = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            self.node_address = address
            parser = mavlink.MAVLink(None)
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == kind and where(msg):
                    return msg
        return None

    def send(self, msg_or_bytes) -> None:
        if self.node_address is None:
            self.receive("HEARTBEAT")
        data = msg_or_bytes if isinstance(msg_or_bytes, bytes) else msg_or_bytes.pack(self.mav)
        self.sock.sendto(data, self.node_address)

    def drain(self) -> None:
        """Drop what the node sent while nobody read (a full buffer would drop the next ACK)."""
        self.sock.setblocking(False)
        try:
            while True:
                self.sock.recv(65535)
        except BlockingIOError:
            pass
        finally:
            self.sock.settimeout(0.1)

    def command(self, command: int, *params, target=(1, 1)):
        params = (list(params) + [0.0] * 7)[:7]
        self.drain()
        self.send(self.mav.command_long_encode(*target, command, 0, *params))
        return self.receive("COMMAND_ACK", 1.0, where=lambda m: m.command == command)

    def close(self) -> None:
        self.sock.close()


# -- frames and encodings -----------------------------------------------------------------------
def test_frames_and_px4_mode_encoding():
    assert protocol.enu_to_ned([1.0, 2.0, 3.0]).tolist() == [2.0, 1.0, -3.0]
    # Level, nose east (the task's yaw 0): NED yaw 90 degrees, no roll or pitch.
    roll, pitch, yaw = protocol.euler(protocol.attitude_enu_to_ned([1.0, 0.0, 0.0, 0.0]))
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12 and yaw == pytest.approx(math.pi / 2)
    # Nose pitched down 10 degrees about the body's left axis (ENU pitch +10): NED pitch -10.
    half = math.radians(10.0) / 2
    _, pitch, _ = protocol.euler(protocol.attitude_enu_to_ned([math.cos(half), 0.0, math.sin(half), 0.0]))
    assert pitch == pytest.approx(-math.radians(10.0))
    rng = np.random.default_rng(0)
    for q in rng.normal(size=(20, 4)):
        q = q / np.linalg.norm(q) * np.sign(q[0])
        assert np.allclose(protocol.attitude_ned_to_enu(protocol.attitude_enu_to_ned(q)), q)
    # PX4's union px4_custom_mode: main mode in byte 2, sub mode in byte 3.
    assert custom_mode(OFFBOARD) == 6 << 16 == 393216
    assert custom_mode(HOLD) == struct.unpack("<I", bytes([0, 0, 4, 3]))[0]
    assert all(mode_from_custom_mode(custom_mode(m)) == m for m in (OFFBOARD, HOLD, LAND, "POSCTL"))
    assert mode_from_custom_mode(9 << 16) is None


def test_setpoint_decoding_rejects_nan_out_of_range_and_other_frames():
    mav = mavlink.MAVLink(None, 1, 191)

    def setpoint(mask=protocol.VELOCITY_MASK, frame=1, p=(0.0, 0.0, 0.0), v=(1.0, 2.0, -0.5)):
        return mav.set_position_target_local_ned_encode(0, 1, 1, frame, mask, *p, *v, 0, 0, 0, 0, 0)

    position, velocity, reason = protocol.local_setpoint(setpoint())
    assert position is None and reason is None and velocity.tolist() == [2.0, 1.0, 0.5]  # NED -> ENU
    position, _, reason = protocol.local_setpoint(setpoint(protocol.POSITION_MASK, p=(1.0, -2.0, -3.0)))
    assert reason is None and position.tolist() == [-2.0, 1.0, 3.0]
    assert "non-finite" in protocol.local_setpoint(setpoint(v=(math.nan, 0.0, 0.0)))[2]
    assert "beyond" in protocol.local_setpoint(setpoint(v=(60.0, 0.0, 0.0)))[2]
    assert "beyond" in protocol.local_setpoint(setpoint(protocol.POSITION_MASK, p=(2e4, 0.0, 0.0)))[2]
    assert "coordinate_frame 8" in protocol.local_setpoint(setpoint(frame=8))[2]
    assert "neither" in protocol.local_setpoint(setpoint(0xFFF))[2]


def test_sim_node_refuses_bad_options_naming_them():
    from uavland.backends.mavlink.sim_node import MavlinkSimNode

    bad = [({"speed_factor": 0.0}, "speed_factor must be in"), ({"port": 70000}, "port must be"),
           ({"rate": 1000.0}, "rate must be"), ({"home": (95.0, 0.0, 0.0)}, "home must be")]  # fmt: skip
    for options, message in bad:
        with pytest.raises(ValueError, match=message):
            MavlinkSimNode(**options)


# -- MAVSDK, a client no one here wrote -----------------------------------------------------------
def test_mavsdk_arms_flies_offboard_and_sees_the_position_move(realtime_node):
    pytest.importorskip("mavsdk", reason="the mavlink extra carries mavsdk")
    from mavsdk import Autopilot, ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import Offboard, VelocityNedYaw
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    node, port = realtime_node
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER))
    try:
        assert drone.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        system = drone.first_autopilot(10.0)
        assert system is not None, "MAVSDK found no autopilot"
        assert system.autopilot_type() == Autopilot.PX4 and system.get_system_id() == 1
        telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
        wait_until(lambda: math.isfinite(telemetry.position_velocity_ned().position.north_m), 5, "a position")
        action.arm()
        wait_until(telemetry.armed, 2, "armed, as MAVSDK sees it")
        offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -1.0, 90.0))  # climb 1 m/s
        offboard.start()
        wait_until(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 2, "OFFBOARD, as MAVSDK sees it")
        wait_until(lambda: telemetry.position_velocity_ned().position.down_m < -1.0, 15, "1 m up")
        offboard.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 90.0))  # 1 m/s north, level
        wait_until(
            lambda: abs(telemetry.position_velocity_ned().velocity.north_m_s - 1.0) < 0.05, 15, "1 m/s"
        )
        start, t0 = telemetry.position_velocity_ned().position, node.vehicle.now
        # 2 s of the vehicle's clock (on a loaded machine the node runs slower than the wall clock)
        wait_until(lambda: node.vehicle.now - t0 >= 2e9, 20, "2 s of vehicle time")
        end, t1 = telemetry.position_velocity_ned().position, node.vehicle.now
        elapsed = (t1 - t0) / 1e9
        # 1 m/s for `elapsed` s. MAVSDK's cached position lags the vehicle's clock by its stream
        # period (1/30 s) on an idle machine and by more on a loaded one (0.115 s seen once under
        # a loaded test suite): a quarter second of lag is allowed, a wrong axis or scale is not.
        assert end.north_m - start.north_m == pytest.approx(elapsed, abs=0.25)
        assert abs(end.east_m - start.east_m) < 0.05 and abs(end.down_m - start.down_m) < 0.05
        offboard.stop()  # MAVSDK hands over to Hold
        wait_until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 2, "Hold after offboard.stop()")
    finally:
        drone.destroy()


def test_streams_at_px4s_onboard_rates_and_agree_with_each_other(realtime_node):
    node, port = realtime_node
    client = Client(port)
    try:
        client.receive("HEARTBEAT")
        for name in protocol.ONBOARD_RATES:  # the link's defaults (an earlier client, MAVSDK, set its own)
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            assert client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 0).result == 0
        client.drain()
        counts, last = {}, {}
        t0, v0 = time.monotonic(), node.vehicle.now
        while time.monotonic() - t0 < 2.0:
            try:
                data, _ = client.sock.recvfrom(65535)
            except TimeoutError:
                continue
            for msg in mavlink.MAVLink(None).parse_buffer(data) or []:
                counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
                last[msg.get_type()] = msg
        seconds = (node.vehicle.now - v0) / 1e9  # of the vehicle's clock
        expected = {n: min(r, 50.0) for n, r in protocol.ONBOARD_RATES.items() if r >= 1}  # 50 Hz chunks
        for name, rate in expected.items():
            assert counts.get(name, 0) == pytest.approx(rate * seconds, rel=0.15, abs=1.5), (name, counts)
        lpn, odometry, gpi = last["LOCAL_POSITION_NED"], last["ODOMETRY"], last["GLOBAL_POSITION_INT"]
        assert gpi.relative_alt == pytest.approx(-1000 * lpn.z, abs=50)  # mm, within a message period
        lat, lon = protocol.local_to_global(lpn.x, lpn.y)
        assert gpi.lat == pytest.approx(lat * 1e7, abs=2000) and gpi.lon == pytest.approx(lon * 1e7, abs=3000)
        assert [odometry.x, odometry.y, odometry.z] == pytest.approx([lpn.x, lpn.y, lpn.z], abs=0.05)
        q = [last["ATTITUDE_QUATERNION"].q1, last["ATTITUDE_QUATERNION"].q2, last["ATTITUDE_QUATERNION"].q3,
             last["ATTITUDE_QUATERNION"].q4]  # fmt: skip
        assert protocol.euler(q)[2] == pytest.approx(last["ATTITUDE"].yaw, abs=0.05)
        assert last["HEARTBEAT"].autopilot == mavlink.MAV_AUTOPILOT_PX4
        assert last["HEARTBEAT"].type == mavlink.MAV_TYPE_QUADROTOR
        assert last["EXTENDED_SYS_STATE"].landed_state in (mavlink.MAV_LANDED_STATE_IN_AIR,
                                                           mavlink.MAV_LANDED_STATE_ON_GROUND)  # fmt: skip
        # SET_MESSAGE_INTERVAL: LOCAL_POSITION_NED off, and it stops.
        assert client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, -1).result == 0
        time.sleep(0.1)
        assert client.receive("LOCAL_POSITION_NED", 0.5) is None
        assert client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 0).result == 0  # the default again
        assert client.receive("LOCAL_POSITION_NED", 0.5) is not None
    finally:
        client.close()


# -- the landing task through backend="mavlink" ---------------------------------------------------
def test_landing_episode_through_the_sim_node(fast_node):
    import gymnasium as gym

    import uavland  # noqa: F401 (registers uavland/Landing-v0)

    node, port, _ = fast_node
    env = gym.make("uavland/Landing-v0", backend="mavlink",
                   backend_options={"url": f"udpin:127.0.0.1:{port}", "timeout": 3.0})  # fmt: skip
    try:
        obs, _ = env.reset(seed=0)
        assert np.all(np.isfinite(obs)) and np.linalg.norm(obs[3:]) < 0.2  # holding at the start
        assert node.vehicle.mode == OFFBOARD and node.vehicle.armed
        steps, done = 0, False
        while not done:
            action = np.clip(-0.5 * obs[:2], -1.0, 1.0).astype(np.float32)  # towards the centre
            obs, reward, terminated, truncated, info = env.step(action)
            steps, done = steps + 1, terminated or truncated
        assert terminated and info["landed"], (steps, obs, info)  # descended and touched the platform
        assert steps <= 40
        assert node.counts["ignored_setpoints"] == 0
    finally:
        env.close()


# -- bad input ----------------------------------------------------------------------------------
def test_malformed_truncated_and_wrong_target_packets_are_ignored(fast_node):
    node, port, _ = fast_node
    client = Client(port)
    try:
        assert client.receive("HEARTBEAT") is not None
        bad_before = node.links[0].counts["bad"]
        good = client.mav.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
        data = good.pack(client.mav)
        corrupted = bytearray(data)
        corrupted[-1] ^= 0xFF  # bad CRC
        for garbage in (
            b"",
            b"\xfd",
            data[:5],
            data[:-3],
            bytes(corrupted),
            bytes(range(256)) * 4,
            b"\x00" * 300,
        ):
            client.send(garbage)
        ack = client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148)
        assert ack is not None and ack.result == 0  # still answering, each datagram parsed on its own
        assert node.links[0].counts["bad"] - bad_before >= 6
        # A command for system 2 is not ours: no ACK, counted.
        wrong_before = node.counts["wrong_target"]
        assert client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148, target=(2, 1)) is None
        assert node.counts["wrong_target"] == wrong_before + 1
        # Unknown commands are answered UNSUPPORTED, a bad arm parameter DENIED.
        assert client.command(31999).result == mavlink.MAV_RESULT_UNSUPPORTED
        assert client.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.5).result == mavlink.MAV_RESULT_DENIED
    finally:
        client.close()


def test_nan_and_out_of_range_setpoints_are_never_flown(fast_node):
    node, port, _ = fast_node
    client = Client(port)
    try:
        client.receive("HEARTBEAT")
        before = node.vehicle.setpoint
        ignored = node.counts["ignored_setpoints"]
        for v in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (100.0, 0.0, 0.0)):
            client.send(client.mav.set_position_target_local_ned_encode(
                0, 1, 1, 1, protocol.VELOCITY_MASK, 0, 0, 0, *v, 0, 0, 0, 0, 0))  # fmt: skip
        client.send(
            client.mav.set_position_target_local_ned_encode(
                0, 2, 1, 1, protocol.VELOCITY_MASK, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0
            )
        )  # system 2: not ours
        wait_until(lambda: node.counts["ignored_setpoints"] == ignored + 3, 2, "three ignored setpoints")
        time.sleep(0.1)
        assert node.vehicle.setpoint is before  # nothing of it reached the vehicle
        assert np.all(np.isfinite(node.vehicle.position()))
    finally:
        client.close()


def test_a_packet_flood_leaves_memory_and_timing_bounded(fast_node):
    import resource

    node, port, _ = fast_node
    client = Client(port)
    try:
        client.receive("HEARTBEAT")
        rss = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # noqa: E731 (KiB, peak)
        before_rss, before_time = rss(), node.vehicle.now
        flood = [
            client.mav.set_position_target_local_ned_encode(
                0, 1, 1, 1, protocol.VELOCITY_MASK, 0, 0, 0, math.nan, 0, 0, 0, 0, 0, 0, 0
            ).pack(client.mav)  # fmt: skip
            for _ in range(100)
        ] + [b"\xfd\xff" + bytes(200)] * 100
        sent, t0 = 0, time.monotonic()
        while time.monotonic() - t0 < 1.5:
            for data in flood:
                try:
                    client.sock.sendto(data, client.node_address)
                    sent += 1
                except BlockingIOError:
                    pass
        # MAVLink's command protocol resends an unanswered command; a loaded machine may need it.
        ack = next(
            filter(None, (client.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148) for _ in range(3))), None
        )
        assert sent > 10_000
        assert ack is not None and ack.result == 0, "the node still answers right after the flood"
        assert node.vehicle.now - before_time > 1e9, "the vehicle kept stepping during the flood"
        assert rss() - before_rss < 50_000, "the flood grew memory by more than 50 MB"
    finally:
        client.close()


# -- faults, each within its bound -------------------------------------------------------------------
def test_no_autopilot_is_a_backend_error_within_timeout():
    from uavland.backends.mavlink.backend import MavlinkBackend

    backend = MavlinkBackend(url=f"udpin:127.0.0.1:{free_port()}", timeout=0.5)
    try:
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="no HEARTBEAT"):
            backend.reset(np.array([0.0, 0.0, 3.0]))
        assert time.monotonic() - t0 < 1.5
    finally:
        backend.close()
    with pytest.raises(ValueError, match="url must be"):
        MavlinkBackend(url="http://example.org")
    with pytest.raises(ValueError, match="stream_rate"):
        MavlinkBackend(url=f"udpin:127.0.0.1:{free_port()}", stream_rate=1.0)


def test_pilot_taking_over_ends_the_episode_and_is_never_fought(fast_node):
    from uavland.backends.mavlink.backend import MavlinkBackend

    node, port, gcs_port = fast_node
    backend = MavlinkBackend(url=f"udpin:127.0.0.1:{port}", timeout=3.0, retries=2)
    pilot = Client(gcs_port)  # a ground station on the other link, at the same time
    try:
        backend.reset(np.array([0.0, 0.0, 3.0]))
        backend.step(np.zeros(3))
        with pytest.raises(BackendError, match="UNSUPPORTED"):  # a denied command names its result
            backend.command(31999, what="a made-up command")
        assert pilot.receive("HEARTBEAT") is not None
        ack = pilot.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 6)  # the pilot: AUTO.LAND
        assert ack.result == 0
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="left offboard control"):
            for _ in range(20):
                backend.step(np.zeros(3))
        assert time.monotonic() - t0 < 1.0 + 2 * backend.control_dt  # one heartbeat + a step
        with pytest.raises(BackendError, match="not taking it over"):
            backend.reset(np.array([0.0, 0.0, 3.0]))
        assert node.vehicle.mode == LAND  # still the pilot's
        wait_until(lambda: not node.vehicle.armed, 10, "landed and disarmed")
    finally:
        backend.close()
        pilot.close()


def test_vanished_client_fails_safe_and_lost_vehicle_is_a_backend_error(fast_node):
    from uavland.backends.mavlink.backend import MavlinkBackend

    node, port, _ = fast_node
    backend = MavlinkBackend(url=f"udpin:127.0.0.1:{port}", timeout=3.0)
    backend.reset(np.array([1.0, 0.0, 3.0]))
    failsafes = node.vehicle.failsafe_events
    backend.close()  # the client vanishes mid-episode: PX4's offboard loss after COM_OF_LOSS_T
    wait_until(lambda: node.vehicle.mode == HOLD, 1.0 / node.speed_factor + 1.0, "Hold after offboard loss")
    assert node.vehicle.failsafe_events == failsafes + 1 and node.vehicle.armed

    # A vehicle that stops talking mid-episode: BackendError within timeout + one step.
    lone, lone_port, _ = make_node(SPEED)
    backend = MavlinkBackend(url=f"udpin:127.0.0.1:{lone_port}", timeout=1.0)
    try:
        backend.reset(np.array([0.0, 0.0, 3.0]))
        backend.step(np.zeros(3))
        lone.close()
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="no LOCAL_POSITION_NED|heartbeat lost"):
            for _ in range(30):
                backend.step(np.zeros(3))
        assert time.monotonic() - t0 < backend.timeout + 0.5
    finally:
        backend.close()
        lone.close()


# -- the policy node, in the envelope shared with the ROS one ---------------------------------------
def test_policy_node_lands_the_pd_baseline_and_refuses_a_start_outside_the_fence(fast_node):
    import argparse
    import json

    from uavland.backends.mavlink import policy_node
    from uavland.safety import EnvelopeError

    node, port, _ = fast_node
    # stale_after 1 s, not the envelope's 0.3: this node shares the test's process and, on a loaded
    # 2-core machine, its position messages can pause longer than that (the envelope then hands back).
    options = dict(url=f"udpin:127.0.0.1:{port}", start=[2.0, -1.0, 3.0], platform=None, fence=None,
                   max_speed=None, stale_after=1.0, on_touchdown="land", episodes=1)  # fmt: skip
    args = argparse.Namespace(policy="pd", **options)
    lines: list[str] = []
    assert policy_node.main(args, log=lines.append) == 0, lines
    flight = json.loads(lines[0])
    assert flight["outcome"] == "touchdown" and flight["landed"], flight
    wait_until(lambda: node.vehicle.mode == LAND, 2, "AUTO.LAND after touchdown (--on-touchdown land)")
    with pytest.raises(EnvelopeError, match="outside"):
        policy_node.main(argparse.Namespace(**{**vars(args), "start": [9.0, 0.0, 3.0]}), log=lines.append)


# -- training through MAVLink: checkpoint on vehicle loss, resume ------------------------------------
@pytest.mark.slow  # ~50 s here, nearly all of it compiling the agent (the general path's jits) twice
def test_training_through_mavlink_survives_a_lost_vehicle(tmp_path):
    pytest.importorskip("uavland.agents.general")
    import json

    from uavland.agents import checkpoint
    from uavland.agents import config as cfg
    from uavland.backends.mavlink.sim_node import MavlinkSimNode
    from uavland.backends.ros import training

    node, port, _ = make_node(SPEED)
    out = tmp_path / "run"
    small = dict(num_envs=1, eval_every=4, eval_episodes=1, warmup_episodes=2, updates_per_transition=1,
                 buffer_size=2000)  # fmt: skip
    config = cfg.default_config("ddpg", episodes=4, **small)
    options = {"url": f"udpin:127.0.0.1:{port}", "timeout": 2.0}
    episodes_file = out / "episodes.jsonl"

    def logged() -> list[str]:
        return episodes_file.read_text().splitlines() if episodes_file.exists() else []

    killer = threading.Thread(
        target=lambda: (wait_until(lambda: len(logged()) >= 2, 60, "2 episodes"), node.close())
    )
    killer.start()
    t0 = time.monotonic()
    assert training.train(config, out, options, backend="mavlink") == training.EXIT_VEHICLE
    killer.join()
    assert json.loads((out / "mavlink.json").read_text())["url"] == options["url"]
    done = checkpoint.read_npz(out / "checkpoint.npz")[1]["episodes_done"]
    assert done >= 2 and [json.loads(x)["episode"] for x in logged()] == list(range(1, done + 1))
    assert time.monotonic() - t0 < 60

    again = MavlinkSimNode(
        port=port, local_port=0, gcs_port=None, speed_factor=SPEED, log=lambda t: None
    ).start()
    try:
        assert training.resume(out) == 0  # the options of mavlink.json, from the checkpoint on
    finally:
        again.close()
    assert [json.loads(x)["episode"] for x in logged()] == [1, 2, 3, 4]
    assert checkpoint.read_npz(out / "checkpoint.npz")[1]["episodes_done"] == 4


# -- the parameter protocol: the cascade's PX4 parameters ---------------------------------------------
def test_parameters_list_read_set_and_a_set_one_changes_the_controller():
    from uavland.backends.mavlink.backend import MavlinkBackend
    from uavland.backends.mavlink.sim_node import PARAM_NAMES

    node, port, _ = make_node(SPEED)
    client = Client(free_port())  # a ground station writing to the node's offboard link
    try:
        client.node_address = ("127.0.0.1", node.ports["offboard API"])
        client.send(client.mav.param_request_list_encode(1, 1))
        values = {}
        deadline = time.monotonic() + 3
        while len(values) < len(PARAM_NAMES) and time.monotonic() < deadline:
            msg = client.receive("PARAM_VALUE", 0.5)
            if msg is not None:
                values[msg.param_id] = (msg.param_value, msg.param_index, msg.param_count)
        assert sorted(values) == PARAM_NAMES and {v[2] for v in values.values()} == {len(PARAM_NAMES)}
        assert values["MPC_XY_VEL_P_ACC"][0] == pytest.approx(1.8)  # PX4's defaults, in PX4's units
        assert values["MPC_TILTMAX_AIR"][0] == pytest.approx(45.0)
        assert values["MC_ROLLRATE_MAX"][0] == pytest.approx(220.0)
        client.send(client.mav.param_request_read_encode(1, 1, b"MPC_XY_P", -1))
        assert client.receive("PARAM_VALUE", 1.0).param_value == pytest.approx(0.95)
        client.send(client.mav.param_set_encode(1, 1, b"MPC_TILTMAX_AIR", 200.0, 9))  # out of range
        assert client.receive("PARAM_VALUE", 1.0).param_value == pytest.approx(45.0)  # refused: unchanged
    finally:
        client.close()

    backend = MavlinkBackend(url=f"udpin:127.0.0.1:{port}", timeout=3.0)
    try:
        backend.reset(np.array([0.0, 0.0, 3.0]))
        for _ in range(20):  # 2 s at 5 m/s east: PX4's MPC_XY_VEL_MAX (12) lets it through
            backend.step(np.array([5.0, 0.0, 0.0]))
        assert backend.read()[1][0] > 4.0
        sender = Client(free_port())
        sender.node_address = ("127.0.0.1", node.ports["offboard API"])
        sender.send(sender.mav.param_set_encode(1, 1, b"MPC_XY_VEL_MAX", 2.0, 9))
        assert (
            sender.receive("PARAM_VALUE", 1.0, where=lambda m: m.param_id == "MPC_XY_VEL_MAX").param_value
            == 2.0
        )
        sender.close()
        for _ in range(30):
            backend.step(np.array([5.0, 0.0, 0.0]))
        assert 1.8 < np.linalg.norm(backend.read()[1][:2]) <= 2.1  # the controller now caps it at 2 m/s
    finally:
        backend.close()
        node.close()
