"""A moving platform's recent poses, as a vehicle plug receives them (ROS, MAVLink).

The plugs of ``uavland/MovingPlatform-v0`` (``uavland.backends.ros.moving``, ``uavland.backends.mavlink.
moving``) receive the deck's position in timed messages and must give the task its position and
velocity at the time of the vehicle's last pose: ``PlatformTrack`` keeps the last poses in time
order and answers that, linearly between the two poses around the time (or the last two, beyond
them), the velocity being that segment's slope (a stream of poses has no velocity). Not
thread-safe: its owner holds its own lock around it.
"""

from __future__ import annotations

import collections
import time

import numpy as np

#: Poses kept (about 2 s of a 50 Hz stream): enough to bracket the vehicle's last stamp.
HISTORY = 100


class PlatformTrack:
    """(time, position) samples of the deck; times in any unit, ``per_second`` of them a second."""

    def __init__(self, per_second: float, history: int = HISTORY):
        self.per_second = float(per_second)
        self._samples: collections.deque = collections.deque(maxlen=history)  # (time, position, monotonic)

    def add(self, t, position) -> bool:
        """Record the deck at ``t``; False (and nothing kept) if ``position`` is not finite. A time
        before the last starts the track over (a restarted clock); a repeated time replaces."""
        position = np.asarray(position, np.float64)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            return False
        if self._samples and t < self._samples[-1][0]:
            self._samples.clear()
        if self._samples and t == self._samples[-1][0]:
            self._samples.pop()
        self._samples.append((t, position, time.monotonic()))
        return True

    def __len__(self) -> int:
        return len(self._samples)

    @property
    def last_time(self):
        return self._samples[-1][0] if self._samples else None

    @property
    def last_position(self) -> np.ndarray | None:
        return self._samples[-1][1].copy() if self._samples else None

    def age(self) -> float:
        """Seconds (monotonic) since the last sample arrived; inf if none."""
        return time.monotonic() - self._samples[-1][2] if self._samples else float("inf")

    def covers(self, t) -> bool:
        """Two samples at least, the last at or after ``t``."""
        return len(self._samples) >= 2 and self._samples[-1][0] >= t

    def at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity (per second) at ``t``; needs two samples (module docstring)."""
        if len(self._samples) < 2:
            raise ValueError("a platform track needs two poses to give a velocity")
        samples = list(self._samples)
        times = np.array([s[0] for s in samples], np.float64)
        after = int(np.searchsorted(times, t, side="left"))  # first sample at or after t
        if after < len(samples) and times[after] == t:  # a sample at t: the segment ending there
            i = max(after, 1)
        else:
            i = min(max(after, 1), len(samples) - 1)
        (t0, p0, _), (t1, p1, _) = samples[i - 1], samples[i]
        velocity = (p1 - p0) / ((t1 - t0) / self.per_second)
        return p0 + velocity * ((t - t0) / self.per_second), velocity
