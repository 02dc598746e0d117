"""A moving platform over ROS: ``RosBackend`` with the platform's pose read at every step.

``gymnasium.make("uavland/MovingPlatform-v0", backend="ros", backend_options={"platform_topic":
..., ...})`` builds ``MovingPlatformRosBackend``: the deck's pose comes on a
geometry_msgs/PoseStamped topic (a motion-capture system's, or ``uavland ros sim-node
--platform-trajectory``'s ``<parent>/uavland_sim/platform``), and ``read_platform()`` gives the
deck's top centre and velocity at the time of the vehicle's last pose, in the task's frame, for
``uavland.task.moving_stepping.MovingStepper``.

- Time: the deck's pose is taken at the stamp of the vehicle pose the last ``read`` returned
  (``last_read_stamp``; in realtime a newer pose may have come since). In lockstep the sim-node stamps both
  with the same simulated time, and ``read_platform`` waits (``timeout``) for the deck's pose of
  that stamp. In realtime it takes the two newest deck poses (the newest at most ``stale_after``
  s old when it arrived) and interpolates, or extrapolates, linearly to the vehicle's stamp.
- Velocity: the backward difference of the deck's two poses around the vehicle's stamp (a topic
  of poses has no velocity; the sim-node's deck moves smoothly, a motion-capture one may need
  filtering upstream).
- Frame: at every reset the base's offset is taken from the deck's pose as ``platform_topic``
  does for a still platform, but horizontally only: the deck's height is read at every step, so
  the task's z stays the vehicle's local z (the ground at 0).

The deck's pose must come at least as often as the vehicle's (the sim-node publishes one with
every vehicle pose); a platform that stands still is ``RosBackend``'s ``platform`` options' job.
"""

from __future__ import annotations

import collections

import numpy as np

from uavland.backends.base import BackendError
from uavland.backends.platform_track import PlatformTrack
from uavland.backends.ros import topics
from uavland.backends.ros.backend import RosBackend


class MovingPlatformRosBackend(RosBackend):
    """``RosBackend`` whose platform moves (module docstring). ``platform_topic`` is required; the
    other options are ``RosBackend``'s (``platform`` and ``platform_param`` are refused: they
    describe a still platform)."""

    def __init__(self, platform_topic: str | None = None, **options):
        if not platform_topic:
            raise ValueError(
                "a moving platform over ROS needs platform_topic (geometry_msgs/PoseStamped of the deck), "
                "e.g. /uavland_sim/platform from `uavland ros sim-node --platform-trajectory line`"
            )
        for still in ("platform", "platform_param"):
            if options.get(still) is not None:
                raise ValueError(
                    f"{still} describes a still platform; the moving one comes on platform_topic"
                )
        self._deck = PlatformTrack(per_second=1e9)  # stamps in ns
        self._stamps: collections.deque = collections.deque(maxlen=50)  # (vehicle position, stamp ns)
        #: Stamp (ns) of the vehicle pose the last ``read`` / ``read_local`` returned (None before one).
        self.last_read_stamp: int | None = None
        super().__init__(platform_topic=platform_topic, **options)

    # -- subscriptions -------------------------------------------------------------------------
    def _on_platform(self, msg) -> None:
        p = topics.vector(msg.pose.position)
        with self._cond:
            if self._deck.add(topics.stamp_ns(msg.header.stamp), p):
                self._platform_pose = p
                self._cond.notify_all()

    def _on_pose(self, msg) -> None:
        super()._on_pose(msg)
        with self._cond:
            self._stamps.append((tuple(topics.vector(msg.pose.position)), topics.stamp_ns(msg.header.stamp)))

    def read_local(self) -> tuple[np.ndarray, np.ndarray]:
        position, velocity = super().read_local()
        with self._cond:  # the stamp of the pose returned (realtime: a newer one may have come since)
            key = tuple(position)
            stamp = next((s for p, s in reversed(self._stamps) if p == key), None)
            self.last_read_stamp = self._pose[1] if stamp is None and self._pose is not None else stamp
        return position, velocity

    def _refresh_platform(self) -> None:
        super()._refresh_platform()
        self.offset[2] = 0.0  # the deck's height is read at every step (module docstring)

    # -- the deck now ----------------------------------------------------------------------------
    def read_platform(self) -> tuple[np.ndarray, np.ndarray]:
        """The deck's top centre (m) and velocity (m/s) at the vehicle's last pose, in the task's
        frame, float32; or ``BackendError`` naming the topic within ``timeout``."""
        with self._cond:
            stamp = self.last_read_stamp
            if stamp is None and self._pose is not None:
                stamp = self._pose[1]
        if stamp is None:
            raise BackendError(f"vehicle at {self.ns}: no pose yet, so no time to read the platform at")
        if self.clock == "lockstep":
            self._wait(lambda: self._deck.covers(stamp), f"platform pose on {self.platform_topic} stamped at "
                       f"the vehicle's ({stamp / 1e9:.3f} s)")  # fmt: skip
        else:
            fresh = lambda: len(self._deck) >= 2 and self._deck.age() <= self.stale_after  # noqa: E731
            self._wait(fresh, f"fresh (< {self.stale_after:g} s old) platform poses on {self.platform_topic}")
        with self._cond:
            position, velocity = self._deck.at(stamp)
        return (position - self.offset).astype(np.float32), velocity.astype(np.float32)
