"""``RosBackend``: the landing task's vehicle over ROS 1 / MAVROS (the paper's "ROS plug").

``gymnasium.make("uavland/Landing-v0", backend="ros", backend_options={...})`` flies the task
through MAVROS's topics and services, so the same code trains against ``uavland ros sim-node``
and flies PX4 SITL + Gazebo or a real PX4 drone. docs/ros.md has the commands and parameters.

What it does, and why (docs/spec.md, section 3, and the pains of gym-gazebo / openai_ros):
- Reads ``<ns>/local_position/pose``, ``<ns>/local_position/velocity_local`` and ``<ns>/state``;
  sends ``<ns>/setpoint_velocity/cmd_vel`` (agent steps) and ``<ns>/setpoint_position/local``
  (resets, hover). Non-finite poses and poses older than the last one are rejected.
- ``clock="realtime"``: steps at 10 Hz of wall clock, as the paper. A background thread streams
  the current setpoint at ``stream_rate`` (20 Hz, above PX4's 2 Hz) at all times: while the agent
  computes, during resets, between episodes. A velocity setpoint is held for at most
  ``velocity_hold`` s; after that the stream hands back to a position hold (hover) where the
  vehicle then is, so a slow learner never flies the vehicle blind.
- ``clock="lockstep"`` (sim-node only): every setpoint message advances the simulator exactly one
  0.1 s control step, so each ``step`` sends one message and waits for the pose it produced. No
  wall-clock timing enters an episode: it is reproducible to the bit, and as fast as the machine.
- ``reset="fly"`` (realtime's default: PX4 SITL, a drone) flies back to the start with position
  setpoints and waits until the vehicle holds there (within ``hold_tolerance`` m and
  ``hold_speed`` m/s for ``hold_time`` s), never teleporting (teleports break PX4's estimator; the
  paper flies back too). Before that, if the vehicle is not in OFFBOARD and armed, it streams
  setpoints for > 1 s, then switches to OFFBOARD (``<ns>/set_mode``) and arms
  (``<ns>/cmd/arming``), each with retries and timeouts. ``reset="teleport"`` (lockstep's default,
  sim-node only) jumps to the start, hovering: an episode then equals the embedded backend's bit
  for bit, whatever the sim-node flew before (a fly-back ends wherever the hold criterion is met,
  so the next episode would depend on the last).
- Every wait has a wall-clock bound: if the vehicle stops publishing, ``step``/``read``/``reset``
  raise ``BackendError`` within ``timeout`` s (plus one control step), naming the topic.
  A restarted vehicle (new sim-node, rebooted MAVROS) is picked up at the next reset.
- The platform: by default its top centre is at the task's ``platform_center`` in the vehicle's
  local frame. Otherwise give ``platform=[x, y, z]`` (local frame, m), ``platform_param`` (a ROS
  parameter holding [x, y, z]) or ``platform_topic`` (geometry_msgs/PoseStamped); it is re-read at
  every reset. Positions are shifted so the task sees the platform at ``platform_center``.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time

import numpy as np

from uavland.backends import base
from uavland.backends.base import CONTROL_DT, BackendError, Platform
from uavland.backends.ros import require_ros, topics

#: Setpoint messages sent in lockstep before asking for OFFBOARD: 1.1 s of stream (PX4: > 1 s).
LOCKSTEP_STREAM_STEPS = 11
RESETS = ("fly", "teleport")
#: s between pings of the ROS master (its loss is reported within ``timeout`` like a dead vehicle's).
MASTER_PING_PERIOD = 0.2
#: s between looks for another node publishing setpoints to the vehicle (and at every reset).
PUBLISHERS_PERIOD = 1.0
DEFAULT_PLATFORM_CENTER = Platform().center


class RosBackend:
    """One MAVROS vehicle behind ``uavland.backends.base.Backend``. Options: module docstring."""

    control_dt = CONTROL_DT

    def __init__(
        self,
        namespace: str = "/mavros",
        clock: str = "realtime",
        reset: str | None = None,
        platform=None,
        platform_param: str | None = None,
        platform_topic: str | None = None,
        platform_center=DEFAULT_PLATFORM_CENTER,
        timeout: float = 2.0,
        stale_after: float = 0.5,
        stream_rate: float = 20.0,
        velocity_hold: float = 0.3,
        hold_tolerance: float = 0.15,
        hold_speed: float = 0.15,
        hold_time: float = 1.0,
        reset_timeout: float = 30.0,
        retries: int = 5,
        node_name: str = "uavland_env",
    ):
        self.rospy = rospy = require_ros()
        self.ns = topics.check_namespace(namespace)
        self.clock = topics.check_clock(clock)
        if reset is None:  # lockstep: an episode must not depend on what the sim-node flew before
            reset = "teleport" if self.clock == "lockstep" else "fly"
        if reset not in RESETS:
            raise ValueError(f"reset must be one of {list(RESETS)}, got {reset!r}")
        if reset == "teleport" and clock != "lockstep":
            raise ValueError("reset='teleport' is the sim-node's test-only jump and needs clock='lockstep'")
        self.reset_mode = reset
        positive = dict(timeout=timeout, stale_after=stale_after, stream_rate=stream_rate,
                        reset_timeout=reset_timeout, velocity_hold=velocity_hold,
                        hold_tolerance=hold_tolerance, hold_speed=hold_speed)  # fmt: skip
        for key, value in positive.items():
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a positive number, got {value!r}")
        if not (isinstance(hold_time, int | float) and hold_time >= 0):
            raise ValueError(f"hold_time must be >= 0 s, got {hold_time!r}")
        if stream_rate <= 2.0:
            raise ValueError(f"stream_rate must exceed PX4's 2 Hz offboard minimum, got {stream_rate!r}")
        if not (isinstance(retries, int) and retries >= 1):
            raise ValueError(f"retries must be an int >= 1, got {retries!r}")
        if sum(x is not None for x in (platform, platform_param, platform_topic)) > 1:
            raise ValueError("give at most one of platform, platform_param, platform_topic")
        self.platform_fixed = None if platform is None else base.point(platform, "platform")
        self.platform_param = platform_param
        self.platform_center = base.point(platform_center, "platform_center")
        self.timeout, self.stale_after, self.velocity_hold = (
            float(timeout),
            float(stale_after),
            float(velocity_hold),
        )
        self.stream_period = 1.0 / stream_rate
        self.hold_tolerance, self.hold_speed, self.hold_time = hold_tolerance, hold_speed, hold_time
        self.reset_timeout, self.retries = reset_timeout, retries
        self.offset = np.zeros(3)  # local frame = task frame + offset

        ensure_node(node_name)
        from geometry_msgs.msg import PoseStamped, TwistStamped

        from uavland.backends.ros.mavros_msgs import State

        self._PoseStamped, self._TwistStamped = PoseStamped, TwistStamped
        self._cond = threading.Condition()
        self._pose = self._velocity = self._state = None  # (value, stamp_ns, received monotonic s)
        self._counts = {"pose": 0, "velocity": 0, "state": 0}
        self._rejected = {"non-finite": 0, "out of order": 0}
        self._platform_pose = None
        self._in_episode = False  # during an episode, a pose older than the last one is rejected
        n = lambda rel: topics.name(self.ns, rel)  # noqa: E731
        self._subs = [
            rospy.Subscriber(n(topics.POSE), PoseStamped, self._on_pose, queue_size=10, tcp_nodelay=True),
            rospy.Subscriber(
                n(topics.VELOCITY), TwistStamped, self._on_velocity, queue_size=10, tcp_nodelay=True
            ),
            rospy.Subscriber(n(topics.STATE), State, self._on_state, queue_size=10, tcp_nodelay=True),
        ]
        if platform_topic is not None:
            self._subs.append(rospy.Subscriber(platform_topic, PoseStamped, self._on_platform, queue_size=1))
        self.platform_topic = platform_topic
        self._pub_vel = rospy.Publisher(n(topics.CMD_VEL), TwistStamped, queue_size=100, tcp_nodelay=True)
        self._pub_pos = rospy.Publisher(
            n(topics.SETPOINT_POSITION), PoseStamped, queue_size=100, tcp_nodelay=True
        )

        # The master's liveness: topics flow peer to peer, so a dead master is otherwise unnoticed.
        self._master_lost: str | None = None
        self._foreign: str | None = (
            None  # another node publishing setpoints (``_look_for_foreign_publishers``)
        )
        self._watchdog = threading.Thread(
            target=self._watch_master, name=f"uavland-master{self.ns}", daemon=True
        )

        # Realtime: the setpoint stream. (kind, vector in the local frame, monotonic s when set)
        self._setpoint = None
        self._next_tick = None
        self._closed = threading.Event()
        self._watchdog.start()
        self._streamer = None
        if clock == "realtime":
            self._streamer = threading.Thread(
                target=self._stream, name=f"uavland-stream{self.ns}", daemon=True
            )
            self._streamer.start()

    # -- Backend interface -------------------------------------------------------------------
    def reset(self, position, leg=None) -> None:
        """Fly (or teleport) to ``position`` (the task's world frame). ``leg`` (a
        ``uavland.safety.Leg``, relative to the platform's top centre; policy node): fly there at no
        more than its speed, and raise ``uavland.safety.EnvelopeTrip`` as soon as the vehicle leaves
        what the leg allows."""
        target = base.point(position, "reset position")
        self.connect()  # also accepts a restarted vehicle's stamps (from zero again)
        local = target + self.offset
        if self.clock == "lockstep" and leg is None:
            self._send("position", local)  # the vehicle is alive and steps (or BackendError)
        if self.reset_mode == "teleport":
            self._ensure_offboard(local)
            self._teleport(local)
        else:
            self._fly_to(local, leg)
        self._next_tick = time.monotonic()
        self._in_episode = True

    def step(self, velocity_setpoint) -> None:
        v = base.velocity_setpoint(velocity_setpoint)
        self._check_owned()
        self._advance("velocity", v)
        self._check_owned()
        state = self._state[0]
        if not (state.mode == topics.OFFBOARD and state.armed):
            raise BackendError(
                f"vehicle at {self.ns} left offboard control during the episode (mode {state.mode!r}, "
                f"armed={state.armed}): PX4 failsafe? The next reset re-engages OFFBOARD"
            )

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        self._check_owned()
        position, velocity = self.read_local()
        return (position - self.offset).astype(np.float32), velocity.astype(np.float32)

    def close(self) -> None:
        self._closed.set()
        if self._streamer is not None:
            self._streamer.join(timeout=2.0)
        self._watchdog.join(timeout=2.0)
        for s in self._subs:
            s.unregister()
        self._pub_vel.unregister()
        self._pub_pos.unregister()

    # -- beyond the interface (policy node) ----------------------------------------------------
    def connect(self) -> None:
        """Wait for the vehicle's state and pose (``timeout``) and read the platform's pose."""
        self._in_episode = False
        self._look_for_foreign_publishers()
        self._check_owned()
        self._wait_vehicle()
        self._refresh_platform()

    def read_local(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity in the vehicle's local frame (float64), fresh or BackendError."""
        if self.clock == "realtime":
            self._wait_fresh_realtime()
        with self._cond:
            if self._pose is None or self._velocity is None:
                raise BackendError(f"vehicle at {self.ns}: no pose since it stopped answering; "
                                   f"the next reset reconnects")  # fmt: skip
            return self._pose[0].copy(), self._velocity[0].copy()

    def state_age(self) -> float:
        """Seconds since the last accepted pose arrived (inf if none). In lockstep 0: time stands
        still between steps, and every step waits for its own pose (or raises)."""
        if self.clock == "lockstep":
            return 0.0
        with self._cond:
            return math.inf if self._pose is None else time.monotonic() - self._pose[2]

    def hold(self, local_position) -> None:
        """Hover at ``local_position`` (local frame): position setpoints from now on, the first one
        sent at once (not at the stream's next tick)."""
        p = base.point(local_position, "hold position")
        if self.clock == "lockstep":
            self._send("position", p)
        else:
            with self._cond:
                self._setpoint = ("position", p, math.inf)
            self._publish_now()

    def hold_here(self) -> None:
        """A position hold where the vehicle last was (``uavland.safety.hand_back``)."""
        with self._cond:
            here = None if self._pose is None else self._pose[0].copy()
        if here is None:
            raise BackendError(f"vehicle at {self.ns}: no pose yet, nowhere to hold")
        self.hold(here)

    def confirm_hold(self) -> None:
        """PX4's Hold mode (``AUTO.LOITER``), confirmed by the vehicle's state, unless it is already
        holding, landing (``AUTO.LAND``) or disarmed: then the setpoint stream may stop safely."""
        with self._cond:
            state = None if self._state is None else self._state[0]
        if state is None:
            raise BackendError(f"vehicle at {self.ns}: no state received, cannot confirm a hold")
        if state.armed and state.mode not in (topics.HOLD, topics.LAND):
            self.set_mode(topics.HOLD)

    def set_mode(self, mode: str) -> None:
        """Ask for ``mode`` (PX4 custom mode) until the state shows it, with retries; or BackendError."""
        from uavland.backends.ros.mavros_msgs import SetMode

        self._call_until(topics.SET_MODE, SetMode, dict(base_mode=0, custom_mode=mode),
                         lambda s: s.mode == mode, f"mode {mode}")  # fmt: skip

    # -- subscriptions -------------------------------------------------------------------------
    def _accept(self, key: str, value: np.ndarray, stamp_ns: int) -> None:
        now = time.monotonic()
        with self._cond:
            if not np.all(np.isfinite(value)):
                self._rejected["non-finite"] += 1
                return
            last = getattr(self, f"_{key}")
            if self._in_episode and last is not None and stamp_ns < last[1]:
                self._rejected["out of order"] += 1
                return
            setattr(self, f"_{key}", (value, stamp_ns, now))
            self._counts[key] += 1
            self._cond.notify_all()

    def _on_pose(self, msg) -> None:
        self._accept("pose", topics.vector(msg.pose.position), topics.stamp_ns(msg.header.stamp))

    def _on_velocity(self, msg) -> None:
        self._accept("velocity", topics.vector(msg.twist.linear), topics.stamp_ns(msg.header.stamp))

    def _on_state(self, msg) -> None:
        with self._cond:
            self._state = (msg, topics.stamp_ns(msg.header.stamp), time.monotonic())
            self._counts["state"] += 1
            self._cond.notify_all()

    def _on_platform(self, msg) -> None:
        p = topics.vector(msg.pose.position)
        if np.all(np.isfinite(p)):
            with self._cond:
                self._platform_pose = p
                self._cond.notify_all()

    # -- waiting -------------------------------------------------------------------------------
    def _wait(self, predicate, what: str, timeout: float | None = None, within: str | None = None) -> None:
        timeout = self.timeout if timeout is None else timeout
        self._check_master()
        with self._cond:
            if self._cond.wait_for(lambda: predicate() or self._master_lost, timeout):
                if self._master_lost is None:
                    return
        self._check_master()
        rejected = ", ".join(f"{n} {k}" for k, n in self._rejected.items() if n)
        raise BackendError(
            f"vehicle at {self.ns} ({self.clock}): no {what} {within or f'within {timeout:g} s'}"
            + (f" (rejected poses: {rejected})" if rejected else "")
            + ". Is MAVROS (or `uavland ros sim-node`) running on this ROS master, with this namespace?"
        )

    def _wait_vehicle(self) -> None:
        state, pose, velocity = (
            topics.name(self.ns, t) for t in (topics.STATE, topics.POSE, topics.VELOCITY)
        )
        self._wait(lambda: self._state is not None and self._state[0].connected, f"connected {state}")
        self._wait(lambda: self._pose is not None and self._velocity is not None, f"{pose} and {velocity}")
        clock_param = topics.sim_name(self.ns, topics.SIM_CLOCK_PARAM)
        try:
            sim_clock = self.rospy.get_param(clock_param, None)
        except Exception:  # noqa: BLE001 (a master without the parameter, or briefly unreachable)
            sim_clock = None
        if sim_clock is not None and sim_clock != self.clock:
            raise BackendError(f"the sim-node at {self.ns} runs clock={sim_clock!r} but this backend has "
                               f"clock={self.clock!r}: start both with the same --clock")  # fmt: skip
        if self.clock == "lockstep":  # a lost first command would wait for a step that never comes
            subscribed = lambda: self._pub_vel.get_num_connections() and self._pub_pos.get_num_connections()  # noqa: E731
            setpoints = (topics.name(self.ns, t) for t in (topics.CMD_VEL, topics.SETPOINT_POSITION))
            self._wait(subscribed, "subscriber to {} and {}".format(*setpoints))

    def _wait_fresh_realtime(self) -> None:
        """Wait for a pose and velocity younger than ``stale_after``, until ``timeout`` after the last
        ones arrived (not after the wait began: a dead vehicle is reported ``timeout`` s after it
        fell silent, the bound docs/ros.md states)."""

        def fresh(sample) -> bool:
            return sample is not None and time.monotonic() - sample[2] <= self.stale_after

        with self._cond:
            arrivals = [s[2] for s in (self._pose, self._velocity) if s is not None]
        last = min(arrivals) if len(arrivals) == 2 else time.monotonic()
        remaining = max(0.0, last + self.timeout - time.monotonic())
        pose, velocity = (topics.name(self.ns, t) for t in (topics.POSE, topics.VELOCITY))
        with self._forgetting_a_lost_vehicle():
            self._wait(lambda: fresh(self._pose) and fresh(self._velocity),
                       f"fresh (< {self.stale_after:g} s old) {pose} and {velocity}", remaining,
                       f"within {self.timeout:g} s of the last ones")  # fmt: skip

    def _watch_master(self) -> None:
        """Ping the master every ``MASTER_PING_PERIOD`` s; it is lost when it refuses the connection
        (killed) or has not answered for ``timeout`` s (hung): ``_check_master`` then raises."""
        from uavland.backends.ros.master import master_uri, ping_master

        uri = master_uri()
        last_answer = time.monotonic()
        pings = 0
        while not self._closed.wait(MASTER_PING_PERIOD):
            answer = ping_master(uri, timeout=min(MASTER_PING_PERIOD * 2, self.timeout))
            if answer is None:
                last_answer = time.monotonic()
                pings += 1
                if pings % round(PUBLISHERS_PERIOD / MASTER_PING_PERIOD) == 0:
                    self._look_for_foreign_publishers()
                continue
            silent = time.monotonic() - last_answer
            if answer == "refused" or silent > self.timeout:
                with self._cond:
                    self._master_lost = (
                        f"the ROS master at ROS_MASTER_URI={uri} stopped answering ({answer}; "
                        f"{silent:.1f} s since its last answer): topics, services and parameters can no "
                        f"longer be trusted. Restart roscore (or PX4's launch file) and the nodes"
                    )
                    self._cond.notify_all()
                return

    def _check_master(self) -> None:
        if self._master_lost is not None:
            raise BackendError(f"vehicle at {self.ns}: {self._master_lost}")

    def _check_owned(self) -> None:
        """The master answers and no other node publishes setpoints to the vehicle."""
        self._check_master()
        if self._foreign is not None:
            raise BackendError(self._foreign)

    def _look_for_foreign_publishers(self) -> None:
        """Another live node publishing setpoints to this vehicle: in lockstep each of its messages
        would be a simulation step (the sim-node ignores them while this backend flies), in
        realtime it fights this backend's stream. Either way the vehicle is not this backend's."""
        from uavland.backends.ros.master import live_publishers, master_uri

        names = {
            topics.name(self.ns, t) for t in (topics.CMD_VEL, topics.SETPOINT_POSITION, topics.SETPOINT_RAW)
        }
        try:
            others = live_publishers(master_uri(), names, timeout=min(1.0, self.timeout))
        except (OSError, ValueError, self.rospy.exceptions.ROSException) as err:
            self.rospy.logwarn_throttle(5.0, f"uavland: could not list the publishers of {self.ns}: {err}")
            return
        others.pop(self.rospy.get_name(), None)
        with self._cond:
            self._foreign = (
                None
                if not others
                else (
                    f"vehicle at {self.ns}: another node publishes setpoints to it: "
                    + "; ".join(f"{node} on {', '.join(ts)}" for node, ts in sorted(others.items()))
                    + f" ({self.clock}: "
                    + (
                        "each message would be a simulation step"
                        if self.clock == "lockstep"
                        else "it fights this backend's setpoint stream"
                    )  # fmt: skip
                    + "). Stop it, or give each vehicle its own namespace"
                )
            )
            self._cond.notify_all()

    # -- sending ---------------------------------------------------------------------------
    def _message(self, kind: str, vector: np.ndarray):
        if kind == "velocity":
            msg = self._TwistStamped()
            topics.set_vector(msg.twist.linear, vector)  # yaw rate 0: yaw held
        else:
            msg = self._PoseStamped()
            topics.set_vector(msg.pose.position, vector)
            msg.pose.orientation.w = 1.0  # yaw 0, as the task holds it
        msg.header.stamp = self.rospy.Time.now()
        msg.header.frame_id = "map"
        return msg

    def _send(self, kind: str, vector: np.ndarray) -> None:
        """Lockstep: one setpoint = one control step; wait for the pose and velocity it produced."""
        with self._cond:
            before = self._counts["pose"], self._counts["velocity"]
        (self._pub_vel if kind == "velocity" else self._pub_pos).publish(self._message(kind, vector))
        with self._forgetting_a_lost_vehicle():
            self._wait(lambda: self._counts["pose"] > before[0] and self._counts["velocity"] > before[1],
                       f"{topics.name(self.ns, topics.POSE)} after a setpoint (lockstep)")  # fmt: skip

    @contextlib.contextmanager
    def _forgetting_a_lost_vehicle(self):
        """A vehicle that stopped answering is forgotten: its last state, pose and velocity are
        dropped, so the next ``connect`` waits for the vehicle's own messages. Otherwise a restarted
        vehicle (disarmed, in Hold) would pass for the lost one (armed, in OFFBOARD) until its
        first state message arrives, and the reset would skip engaging OFFBOARD."""
        try:
            yield
        except BackendError:
            with self._cond:
                self._pose = self._velocity = self._state = None
            raise

    def _advance(self, kind: str, vector: np.ndarray) -> None:
        """Hold a setpoint for one control step (either clock)."""
        if self.clock == "lockstep":
            self._send(kind, vector)
            return
        now = time.monotonic()
        with self._cond:
            self._setpoint = (kind, vector, now)
        self._publish_now()
        if self._next_tick is None or now - self._next_tick > CONTROL_DT:
            self._next_tick = now  # fell behind (slow agent): start a new 10 Hz schedule
        self._next_tick += CONTROL_DT
        while (delay := self._next_tick - time.monotonic()) > 0:
            if self._closed.wait(delay):
                raise BackendError(f"backend for {self.ns} was closed")
        self._wait_fresh_realtime()

    def _publish_now(self) -> None:
        with self._cond:
            setpoint = self._setpoint
        if setpoint is None:
            return
        kind, vector, since = setpoint
        if kind == "velocity" and time.monotonic() - since > self.velocity_hold:
            # The agent has not spoken for too long: hover where the vehicle is now.
            with self._cond:
                here = self._pose[0].copy() if self._pose is not None else None
                if here is not None and self._setpoint is setpoint:
                    self._setpoint = ("position", here, math.inf)
                setpoint = self._setpoint
            kind, vector, _ = setpoint
            if kind == "velocity":
                vector = np.zeros(3)
        (self._pub_vel if kind == "velocity" else self._pub_pos).publish(self._message(kind, vector))

    def _stream(self) -> None:
        """Realtime: the setpoint stream PX4 needs, at all times while the backend is open."""
        while not self._closed.wait(self.stream_period):
            if self.rospy.is_shutdown():
                return
            try:
                self._publish_now()
            except Exception as err:  # noqa: BLE001 (keep streaming through a transient error)
                self.rospy.logwarn_throttle(5.0, f"uavland: setpoint stream {self.ns}: {err}")

    # -- reset ---------------------------------------------------------------------------------
    def _call(self, service: str, srv_class, request: dict):
        """One service call, bounded by ``timeout`` (rospy's own calls can block forever on a vehicle
        that accepted the connection and then froze, so the call runs in a daemon thread)."""
        name = topics.name(self.ns, service) if not service.startswith("/") else service
        outcome: list = []

        def call() -> None:
            try:
                self.rospy.wait_for_service(name, timeout=self.timeout)
                outcome.append(self.rospy.ServiceProxy(name, srv_class)(**request))
            except Exception as err:  # noqa: BLE001 (reported below, in the caller's thread)
                outcome.append(err)

        worker = threading.Thread(target=call, name=f"uavland-call{name}", daemon=True)
        worker.start()
        deadline = time.monotonic() + 2 * self.timeout  # finding the service, then the call itself
        while worker.is_alive() and time.monotonic() < deadline and self._master_lost is None:
            worker.join(0.05)
        self._check_master()  # a lost master, not a service lookup that timed out, is the cause
        if not outcome:
            raise BackendError(f"service {name} did not answer within {2 * self.timeout:g} s")
        if isinstance(outcome[0], Exception):
            raise BackendError(f"service {name} failed: {outcome[0]}") from outcome[0]
        return outcome[0]

    def _call_until(self, service: str, srv_class, request: dict, done, what: str, between=None) -> None:
        """Call a service until the vehicle's state shows ``done``: PX4 may refuse or lag a request."""
        for _ in range(self.retries):
            with self._cond:
                if done(self._state[0]):
                    return
            self._call(service, srv_class, request)
            try:
                self._wait(lambda: done(self._state[0]), what, timeout=1.0)
                return
            except BackendError:
                if between is not None:
                    between()
        state = self._state[0] if self._state else None
        raise BackendError(
            f"vehicle at {self.ns} refused {what} {self.retries} times "
            f"(mode {getattr(state, 'mode', None)!r}, armed={getattr(state, 'armed', None)}); "
            f"PX4 needs a setpoint stream (> 2 Hz for > 1 s) "
            f"before OFFBOARD and a healthy estimator to arm"
        )

    def _offboard_and_armed(self) -> bool:
        with self._cond:
            state = self._state[0]
        return state.mode == topics.OFFBOARD and state.armed

    def _ensure_offboard(self, local_target: np.ndarray) -> None:
        """Stream, then OFFBOARD, then arm (PX4 refuses OFFBOARD without a prior stream)."""
        from uavland.backends.ros.mavros_msgs import CommandBool, SetMode

        if self._offboard_and_armed():
            return

        if self.clock == "lockstep":
            for _ in range(LOCKSTEP_STREAM_STEPS):
                self._send("position", local_target)
            keep_streaming = lambda: self._send("position", local_target)  # noqa: E731
        else:
            with self._cond:
                self._setpoint = ("position", local_target, math.inf)
            self._closed.wait(1.0 + 3 * self.stream_period)
            keep_streaming = None
        self._call_until(topics.SET_MODE, SetMode, dict(base_mode=0, custom_mode=topics.OFFBOARD),
                         lambda s: s.mode == topics.OFFBOARD, "OFFBOARD", keep_streaming)  # fmt: skip
        self._call_until(topics.ARMING, CommandBool, dict(value=True), lambda s: s.armed, "arming",
                         keep_streaming)  # fmt: skip

    def _fly_to(self, local_target: np.ndarray, leg=None) -> None:
        """Fly to the target with position setpoints until the vehicle holds there. With a leg, the
        setpoint moves toward the target at the leg's speed and every reading is checked."""
        need = round(self.hold_time / CONTROL_DT)
        held = 0
        position, _ = self.read_local()
        carrot = local_target if leg is None else position
        platform = self.offset + self.platform_center  # the leg is relative to the platform's top centre
        for _ in range(math.ceil(self.reset_timeout / CONTROL_DT)):
            if leg is not None:
                carrot = leg.setpoint(carrot - platform, local_target - platform, CONTROL_DT) + platform
            self._ensure_offboard(carrot)  # also after a failsafe or a restarted vehicle
            self._advance("position", carrot)
            position, velocity = self.read_local()
            if leg is not None and (reason := leg.violation(position - platform, velocity)):
                from uavland.safety import EnvelopeTrip

                raise EnvelopeTrip(reason)
            close = np.linalg.norm(position - local_target) <= self.hold_tolerance
            held = held + 1 if close and np.linalg.norm(velocity) <= self.hold_speed else 0
            if held > need:
                with self._cond:
                    self._setpoint = ("position", local_target, math.inf)
                return
        raise BackendError(
            f"vehicle at {self.ns} did not hold the start {local_target.tolist()} (local frame) within "
            f"{self.reset_timeout:g} s of flying back (last position {position.tolist()})"
        )

    def _teleport(self, local_target: np.ndarray) -> None:
        from std_srvs.srv import Trigger

        self._send("position", local_target)  # the sim-node jumps to the last position setpoint
        with self._cond:
            before = self._counts["pose"], self._counts["velocity"]
        reply = self._call(topics.sim_name(self.ns, topics.SIM_TELEPORT), Trigger, {})
        if not reply.success:
            raise BackendError(f"sim-node at {self.ns} refused to teleport: {reply.message}")
        expected = local_target.astype(np.float32).astype(np.float64)  # the simulator's precision

        # Pose and velocity come on separate topics, in either order, and a message of the flight
        # before may still be on its way when the counts are read: wait for the hover itself.
        def arrived() -> bool:
            counted = self._counts["pose"] > before[0] and self._counts["velocity"] > before[1]
            return counted and np.array_equal(self._pose[0], expected) and not np.any(self._velocity[0])

        self._wait(arrived, f"{topics.name(self.ns, topics.POSE)} and "
                   f"{topics.name(self.ns, topics.VELOCITY)} after teleport")  # fmt: skip

    def _refresh_platform(self) -> None:
        if self.platform_fixed is not None:
            platform = self.platform_fixed
        elif self.platform_param is not None:
            try:
                platform = base.point(
                    self.rospy.get_param(self.platform_param), f"parameter {self.platform_param}"
                )
            except KeyError as err:
                raise BackendError(
                    f"ROS parameter {self.platform_param} (platform [x, y, z]) is not set"
                ) from err
        elif self.platform_topic is not None:
            self._wait(lambda: self._platform_pose is not None, f"platform pose on {self.platform_topic}")
            with self._cond:
                platform = self._platform_pose.copy()
        else:
            platform = self.platform_center
        self.offset = platform - self.platform_center


def ensure_node(name: str = "uavland_env") -> None:
    """Start this process's ROS node if it has none, after checking the master answers (rospy
    would otherwise wait for it forever)."""
    from uavland.backends.ros.master import require_master

    rospy = require_ros()
    if rospy.core.is_initialized():
        return
    require_master()
    rospy.init_node(name, anonymous=True, disable_signals=True)
