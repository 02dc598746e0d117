"""``uavland ros sim-node``: the embedded simulator served as a ROS node that looks like MAVROS + PX4.

The node offers MAVROS's topics and services (``uavland.backends.ros.topics``) and applies PX4's offboard
rules, so that code written against it flies a real PX4 (SITL + Gazebo, or a drone) through a real
MAVROS unchanged. It is what the tests, and users without PX4, run against.

Two clocks:
- ``realtime``: the vehicle advances with the wall clock (``rate`` physics chunks per second,
  default 50 Hz) under the latest setpoint, as PX4 SITL + Gazebo do. Stamps are wall time.
- ``lockstep``: the vehicle advances exactly one control step (0.1 s) per setpoint message and
  publishes ``/clock``; time stands still in between. Training through ROS then runs as fast as
  the machine allows and is reproducible to the bit: the same jitted ``control_step`` as
  ``uavland.backends.embedded.EmbeddedBackend``, without the step-timing jitter of pausing and
  unpausing Gazebo. Stamps are simulated time.

PX4's offboard rules (``uavland.backends.simulated_px4``, shared with the MAVLink sim-node), in the
node's clock (simulated time in lockstep):
- OFFBOARD is accepted only while a setpoint stream runs: setpoints at least every
  ``1 / MIN_STREAM_RATE`` s for at least ``MIN_STREAM_DURATION`` s. Otherwise the mode request is
  sent (``mode_sent=True``, as MAVROS answers) but the vehicle stays in its mode.
- In OFFBOARD, if no setpoint arrives for ``COM_OF_LOSS_T`` s the vehicle fails safe: Hold
  (``AUTO.LOITER``, position hold where it is; PX4's default) or Land (``--offboard-loss land``).
- Arming is refused in OFFBOARD without a stream; disarming is refused in the air.
- ``AUTO.LAND`` descends at ``MPC_LAND_SPEED`` holding x, y, and disarms on the ground.

Not MAVROS: with ``platform_path`` (``--platform-trajectory``) the node also moves a platform and
publishes its top centre on ``<parent>/uavland_sim/platform`` (geometry_msgs/PoseStamped) with
every vehicle pose, stamped alike (``uavland.backends.ros.moving`` reads it); the vehicle does not collide
with it (the task's rules do, docs/moving.md).

Not MAVROS, test-only: ``<parent>/uavland_sim/teleport`` (std_srvs/Trigger) puts the vehicle
hovering at the last position setpoint. The landing backend uses it only with
``reset="teleport"``, for bit-exact comparisons with the embedded backend; the default reset
flies back, as the paper does and as a real vehicle must.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from uavland.backends.embedded import SimParams
from uavland.backends.ros import topics
from uavland.backends.simulated_px4 import COM_OF_LOSS_T, FLOWN_MODES, Setpoint, SimVehicle

STATE_PERIOD = 1.0  # s, MAVROS publishes state on every heartbeat (1 Hz) and on changes


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate ``v`` by the unit quaternion ``q = (w, x, y, z)``."""
    w, u = q[0], q[1:]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


class SimNode:
    """The ROS side: MAVROS's topics and services around a ``SimVehicle``."""

    def __init__(
        self,
        namespace: str = "/mavros",
        clock: str = "realtime",
        spawn=(0.0, 0.0, 0.0),
        rate: float = 50.0,
        offboard_loss: str = "hold",
        loss_timeout: float = COM_OF_LOSS_T,
        publish_clock: bool = True,
        platform_path=None,
    ):
        from uavland.backends.ros import require_ros

        rospy = require_ros()
        self.rospy = rospy
        self.ns = topics.check_namespace(namespace)
        self.clock = topics.check_clock(clock)
        if not (math.isfinite(rate) and 1.0 <= rate <= 250.0):
            raise ValueError(f"rate must be in [1, 250] Hz, got {rate!r}")
        if clock == "lockstep":
            params = SimParams()  # one agent step per setpoint message
        else:  # finer chunks so a setpoint takes effect within 1/rate s, as on PX4
            physics_dt = SimParams().physics_dt
            params = SimParams(control_dt=physics_dt * max(1, round(1.0 / rate / physics_dt)))
        self.vehicle = SimVehicle(params, spawn, offboard_loss, loss_timeout)
        self.lock = threading.Lock()
        self.publish_clock = publish_clock and clock == "lockstep"
        self.last_state_publish = None
        self.owner, self.foreign_setpoints = None, 0  # lockstep: ``_from_owner``
        self.last_state = None

        from geometry_msgs.msg import PoseStamped, TwistStamped
        from rosgraph_msgs.msg import Clock
        from std_srvs.srv import Trigger

        from uavland.backends.ros.mavros_msgs import CommandBool, PositionTarget, SetMode, State

        n = lambda rel: topics.name(self.ns, rel)  # noqa: E731
        latch = clock == "lockstep"  # in lockstep nothing moves between commands: late joiners need the last
        self.pub_pose = rospy.Publisher(n(topics.POSE), PoseStamped, queue_size=10, latch=latch)
        self.pub_velocity = rospy.Publisher(n(topics.VELOCITY), TwistStamped, queue_size=10, latch=latch)
        self.pub_state = rospy.Publisher(n(topics.STATE), State, queue_size=10, latch=True)
        #: t (s of the vehicle's clock) -> the moving platform's top centre, world ENU (or None).
        self.platform_path = platform_path
        self.pub_platform = None
        if platform_path is not None:
            platform = topics.sim_name(self.ns, topics.SIM_PLATFORM)
            self.pub_platform = rospy.Publisher(platform, PoseStamped, queue_size=10, latch=latch)
        self.pub_clock = (
            rospy.Publisher(topics.CLOCK, Clock, queue_size=10, latch=True) if self.publish_clock else None
        )
        self._msg = {"pose": PoseStamped, "twist": TwistStamped, "state": State, "clock": Clock}
        rospy.set_param(topics.sim_name(self.ns, topics.SIM_CLOCK_PARAM), clock)
        self.subs = [
            rospy.Subscriber(n(topics.CMD_VEL), TwistStamped, self._on_cmd_vel, queue_size=100),
            rospy.Subscriber(n(topics.SETPOINT_POSITION), PoseStamped, self._on_position, queue_size=100),
            rospy.Subscriber(n(topics.SETPOINT_RAW), PositionTarget, self._on_raw, queue_size=100),
        ]
        self.services = [
            rospy.Service(n(topics.SET_MODE), SetMode, self._on_set_mode),
            rospy.Service(n(topics.ARMING), CommandBool, self._on_arming),
            rospy.Service(topics.sim_name(self.ns, topics.SIM_TELEPORT), Trigger, self._on_teleport),
        ]
        with self.lock:
            self._publish(force_state=True)

    # -- time stamps -------------------------------------------------------------------------
    def _stamp_ns(self) -> int:
        return self.vehicle.now if self.clock == "lockstep" else time.time_ns()  # MAVROS: ROS time now

    # -- publishing (caller holds the lock) --------------------------------------------------
    def _publish(self, force_state: bool = False) -> None:
        v, stamp_ns = self.vehicle, self._stamp_ns()
        stamp = topics.stamp(stamp_ns)
        if self.pub_clock is not None:
            self.pub_clock.publish(self._msg["clock"](clock=stamp))
        pose = self._msg["pose"]()
        pose.header.stamp, pose.header.frame_id = stamp, "map"
        topics.set_vector(pose.pose.position, v.position())
        q = v.attitude()
        o = pose.pose.orientation
        o.w, o.x, o.y, o.z = (float(c) for c in q)
        twist = self._msg["twist"]()
        twist.header.stamp, twist.header.frame_id = stamp, "map"
        topics.set_vector(twist.twist.linear, v.velocity())
        topics.set_vector(twist.twist.angular, _rotate(q, np.asarray(v.state.body_rates, np.float64)))
        if self.pub_platform is not None:  # the deck first, stamped as the vehicle's pose
            deck = self._msg["pose"]()
            deck.header.stamp, deck.header.frame_id = stamp, "map"
            topics.set_vector(deck.pose.position, self.platform_path(v.now / 1e9))
            deck.pose.orientation.w = 1.0
            self.pub_platform.publish(deck)
        self.pub_pose.publish(pose)
        self.pub_velocity.publish(twist)
        state = (v.armed, v.mode)
        due = self.last_state_publish is None or stamp_ns - self.last_state_publish >= int(STATE_PERIOD * 1e9)
        if force_state or due or state != self.last_state:
            msg = self._msg["state"](connected=True, armed=v.armed, guided=v.mode in FLOWN_MODES, mode=v.mode)
            msg.manual_input = False
            msg.system_status = topics.MAV_STATE_ACTIVE if v.armed else topics.MAV_STATE_STANDBY
            msg.header.stamp = stamp
            self.pub_state.publish(msg)
            self.last_state_publish, self.last_state = stamp_ns, state

    # -- callbacks ---------------------------------------------------------------------------
    def _setpoint(self, setpoint: Setpoint, msg=None) -> None:
        if not (
            np.all(np.isfinite(setpoint.velocity))
            and (setpoint.position is None or np.all(np.isfinite(setpoint.position)))
        ):
            self.rospy.logwarn_throttle(5.0, "uavland sim-node: ignoring a non-finite setpoint")
            return
        if self.clock == "lockstep" and not self._from_owner(msg):
            return
        with self.lock:
            self.vehicle.receive_setpoint(setpoint)
            if self.clock == "lockstep":
                self.vehicle.step()
                self._publish()

    def _from_owner(self, msg) -> bool:
        """Lockstep: each setpoint is a step, so steps come from one node at a time (the owner: the
        first sender, until it no longer publishes to this node). Another node's setpoints are
        ignored while the owner is connected (issue 14: a foreign publisher changed episodes)."""
        caller = getattr(msg, "_connection_header", {}).get("callerid")
        if caller is None or caller == self.owner:
            return True
        connected = {c.header.get("callerid") for sub in self.subs if sub.impl for c in sub.impl.connections
                     if getattr(c, "header", None)}  # fmt: skip
        if self.owner in connected:
            self.foreign_setpoints += 1
            why = f"{self.foreign_setpoints} so far; each setpoint is a step"
            self.rospy.logwarn_throttle(
                2.0,
                f"uavland sim-node {self.ns}: lockstep: ignoring setpoints from {caller} while "
                f"{self.owner} flies this vehicle ({why})",
            )
            return False
        self.owner = caller
        return True

    def _on_cmd_vel(self, msg) -> None:
        self._setpoint(Setpoint(None, topics.vector(msg.twist.linear)), msg)

    def _on_position(self, msg) -> None:
        self._setpoint(Setpoint(topics.vector(msg.pose.position), np.zeros(3)), msg)

    def _on_raw(self, msg) -> None:
        from uavland.backends.ros.mavros_msgs import PositionTarget as PT

        mask = msg.type_mask
        use_position = not mask & (PT.IGNORE_PX | PT.IGNORE_PY | PT.IGNORE_PZ)
        use_velocity = not mask & (PT.IGNORE_VX | PT.IGNORE_VY | PT.IGNORE_VZ)
        position = topics.vector(msg.position) if use_position else None
        velocity = topics.vector(msg.velocity) if use_velocity else np.zeros(3)
        if position is None and not use_velocity:
            self.rospy.logwarn_throttle(5.0, "uavland sim-node: setpoint_raw needs position and/or velocity")
            return
        self._setpoint(Setpoint(position, velocity), msg)

    def _on_set_mode(self, req):
        with self.lock:
            sent, _ = self.vehicle.set_mode(req.custom_mode)
            self._publish_state_now()
        return sent

    def _on_arming(self, req):
        with self.lock:
            success, result = self.vehicle.arm(bool(req.value))
            self._publish_state_now()
        return success, result

    def _on_teleport(self, _req):
        with self.lock:
            ok, message = self.vehicle.teleport()
            if ok:
                self._publish(force_state=True)
        return ok, message

    def _publish_state_now(self) -> None:
        if (self.vehicle.armed, self.vehicle.mode) != self.last_state:
            self._publish(force_state=True)

    # -- running -----------------------------------------------------------------------------
    def spin(self) -> None:
        """Lockstep: serve until shutdown. Realtime: advance with the wall clock until shutdown."""
        rospy = self.rospy
        if self.clock == "lockstep":
            while not rospy.is_shutdown():
                time.sleep(0.1)
            return
        period = self.vehicle.step_ns
        next_tick = time.monotonic_ns()
        while not rospy.is_shutdown():
            with self.lock:
                self.vehicle.step()
                self._publish()
            next_tick += period
            delay = next_tick - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
            elif delay < -period:  # behind (machine busy): run slower than real time, never in bursts
                next_tick = time.monotonic_ns()


def run(namespace: str, clock: str, spawn, rate: float, offboard_loss: str, loss_timeout: float,
        publish_clock: bool = True, platform_path=None) -> int:  # fmt: skip
    """Start the node (its name follows the namespace, so several vehicles can run) and spin."""
    from uavland.backends.ros import require_ros
    from uavland.backends.ros.master import require_master

    rospy = require_ros()
    ns = topics.check_namespace(namespace)
    require_master()  # rospy.init_node would wait for a master forever
    node_name = ns.rsplit("/", 1)[0].strip("/").replace("/", "_") + "_" if ns.count("/") > 1 else ""
    rospy.init_node(node_name + "uavland_sim", disable_signals=False)
    node = SimNode(ns, clock, spawn, rate, offboard_loss, loss_timeout, publish_clock, platform_path)
    rospy.loginfo(f"uavland sim-node: {ns} ({clock}), vehicle on the ground at {list(spawn)}")
    print(f"uavland sim-node ready: namespace {ns}, clock {clock}", flush=True)
    node.spin()
    return 0
