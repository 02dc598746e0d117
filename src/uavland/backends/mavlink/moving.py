"""A moving platform over MAVLink: ``MavlinkBackend`` with the deck's pose from LANDING_TARGET.

``gymnasium.make("uavland/MovingPlatform-v0", backend="mavlink", backend_options={"url": ...})``
builds ``MovingPlatformMavlinkBackend``. The deck's top centre comes in LANDING_TARGET (#149, the
message PX4 takes a landing target's position in) with ``position_valid`` = 1 and ``frame`` =
MAV_FRAME_LOCAL_NED, ``time_usec`` in the vehicle's boot time: ``uavland mavlink sim-node
--platform-trajectory`` sends one with every LOCAL_POSITION_NED; a motion-capture bridge would
send its own. ``read_platform()`` gives the deck's top centre and velocity at the time of the
LOCAL_POSITION_NED the last ``read`` returned (``last_read_ms``), by
``uavland.backends.platform_track`` (linear between the deck's poses around that time, velocity
their slope), waiting up to ``timeout`` for a pose at or after it;
in the task's frame, shifted horizontally at every reset so that the deck is at the task's platform
centre (as ``uavland.backends.ros.moving``; the deck's height is read at every step).
"""

from __future__ import annotations

import collections

import numpy as np

from uavland.backends.mavlink import protocol
from uavland.backends.mavlink.backend import MavlinkBackend
from uavland.backends.platform_track import PlatformTrack


class MovingPlatformMavlinkBackend(MavlinkBackend):
    """``MavlinkBackend`` whose platform moves (module docstring); ``MavlinkBackend``'s options but
    ``platform`` (a still platform's)."""

    def __init__(self, **options):
        if options.get("platform") is not None:
            raise ValueError("platform describes a still platform; the moving one comes in LANDING_TARGET")
        self._deck = PlatformTrack(per_second=1e6)  # time_usec
        self._times: collections.deque = collections.deque(maxlen=50)  # (vehicle position, time_boot_ms)
        #: time_boot_ms of the LOCAL_POSITION_NED the last ``read`` / ``read_local`` returned, and
        #: what it returned (local ENU position and velocity).
        self.last_read_ms: int | None = None
        self.last_local: tuple[np.ndarray, np.ndarray] | None = None
        super().__init__(**options)

    def _on_position(self, msg) -> None:
        with self._cond:
            self._times.append((tuple(protocol.ned_to_enu([msg.x, msg.y, msg.z])), msg.time_boot_ms))
        super()._on_position(msg)

    def read_local(self) -> tuple[np.ndarray, np.ndarray]:
        position, velocity = super().read_local()
        with self._cond:  # the time of the sample returned (a newer one may have come since)
            key = tuple(position)
            ms = next((t for p, t in reversed(self._times) if p == key), None)
            self.last_read_ms = self._position[0] if ms is None else ms
            self.last_local = (position.copy(), velocity.copy())
        return position, velocity

    def _on_message(self, kind: str, msg) -> None:
        if (
            kind != "LANDING_TARGET"
            or not msg.position_valid
            or msg.frame != self.mavlink.MAV_FRAME_LOCAL_NED
        ):
            return
        with self._cond:
            if self._deck.add(int(msg.time_usec), protocol.ned_to_enu([msg.x, msg.y, msg.z])):
                self._cond.notify_all()

    def connect(self) -> None:
        """``MavlinkBackend.connect``, then the deck's pose: the task's frame follows it horizontally."""
        super().connect()
        self._wait(lambda: len(self._deck) > 0, "LANDING_TARGET (the moving platform's pose)")
        with self._cond:
            deck = self._deck.last_position
        self.offset = deck - self.platform_center
        self.offset[2] = 0.0

    def read_platform(self) -> tuple[np.ndarray, np.ndarray]:
        """The deck's top centre (m) and velocity (m/s) at the vehicle's last position, in the task's
        frame, float32; ``BackendError`` within ``timeout`` if no pose of that time comes."""
        if self.last_read_ms is None:
            self.read_local()
        t_us = self.last_read_ms * 1000
        self._wait(
            lambda: self._deck.covers(t_us), f"LANDING_TARGET at the vehicle's time ({t_us / 1e6:.3f} s)"
        )
        with self._cond:
            position, velocity = self._deck.at(t_us)
        return (position - self.offset).astype(np.float32), velocity.astype(np.float32)
