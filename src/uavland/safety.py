"""The safety envelope a policy flies within on a real vehicle, for every plug (ROS, MAVLink...).

Pure numpy, no middleware: a plug (``uavland.backends.ros.policy_node``; a MAVLink node) builds one
``SafetyEnvelope`` from the operator's limits and asks it before anything moves and at every
step. Frames and units: the task frame (position relative to the platform's top centre, m; ENU),
velocities in m/s, ages in s.

API
---
``SafetyEnvelope(fence_min, fence_max, max_speed, speed_margin, stale_after)``
    The operator's limits (defaults below), checked when built (``EnvelopeError`` naming the bad
    value). ``max_speed`` is the operator's, never a policy file's.
``envelope.check_start(start, platform) -> ndarray``
    The start relative to the platform (``platform``: its top centre in the start's frame), or
    ``EnvelopeError`` if that lies outside the fence: call before anything moves.
``envelope.policy_speed(declared, source) -> float``
    A policy's declared ``max_horizontal_speed``; ``EnvelopeError`` if above ``max_speed``.
``envelope.outside(position) -> str | None``
    Why a position (or a position setpoint) is outside the fence, or None.
``envelope.leg(origin) -> Leg``
    The fly-to-start leg from ``origin`` (where the vehicle is when it begins): ``leg.violation(
    position, velocity)`` allows the box spanned by the fence and ``origin`` +- ``LEG_MARGIN`` (a
    vehicle on the ground below the fence floor may climb into it) and the measured-speed limit;
    ``leg.setpoint(carrot, target, dt)`` moves a position setpoint toward the target at no more
    than ``max_speed``, inside the fence. A plug raises ``EnvelopeTrip(reason)`` on a violation.
``envelope.violation(obs, state_age) -> str | None``
    Before each policy step: non-finite or stale state, outside the fence, measured speed above
    ``speed_margin * max_speed``.
``envelope.limit(velocity_setpoint) -> ndarray``
    The setpoint scaled down (direction kept) to ``max_speed``.
``envelope.velocity_violation(position, velocity_setpoint, dt) -> str | None``
    A velocity setpoint that would carry the vehicle outside the fence within ``dt``.
``hand_back(vehicle, reason) -> str``
    Hand the vehicle back: ``vehicle.hold_here()`` (command a position hold where it is, at
    once) then ``vehicle.confirm_hold()`` (switch the FCU to its hold mode and wait until it
    shows); returns the reason, with why the hold was not confirmed if it was not. A plug calls
    it on every trip and on every exit (Ctrl-C included): never leave a last velocity flying.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

#: Default fence: the default starts reach 3 m out (``LandingParams.start_half_width``) and 2 m up.
FENCE_MIN = (-5.0, -5.0, -0.5)
FENCE_MAX = (5.0, 5.0, 4.0)
#: m: how far around its origin the fly-to-start leg may wander outside the fence (a vehicle
#: handed back just outside it, or resting below its floor, still settling as the leg begins).
LEG_MARGIN = 0.5
#: m/s: the task's default ``max_horizontal_speed``, which the default policies were trained with.
MAX_SPEED = 3.0


class EnvelopeError(ValueError):
    """A limit, a start or a policy file the envelope refuses before anything moves."""


class EnvelopeTrip(Exception):
    """Raised by a plug's vehicle code (e.g. during the fly-to-start leg) when a check fails: the
    caller hands the vehicle back (``hand_back``). ``str(trip)`` is the reason."""


def _vector(value, what: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise EnvelopeError(f"{what} must be a finite [x, y, z], got {value!r}")
    return v


@dataclass(frozen=True)
class SafetyEnvelope:
    """Limits the policy flies within; task frame (relative to the platform's top centre), SI units."""

    fence_min: tuple[float, float, float] = FENCE_MIN
    fence_max: tuple[float, float, float] = FENCE_MAX
    max_speed: float = MAX_SPEED  # m/s: commanded setpoints are scaled to this; policies may not ask more
    speed_margin: float = 1.5  # a measured speed above margin * max_speed hands back
    stale_after: float = 0.3  # s

    def __post_init__(self):
        try:
            lo, hi = _vector(self.fence_min, "fence_min"), _vector(self.fence_max, "fence_max")
        except EnvelopeError as err:
            raise EnvelopeError(f"geofence: {err}") from None
        if np.any(lo >= hi):
            raise EnvelopeError(f"geofence needs fence_min < fence_max on every axis, got {self.fence_min} / "
                                f"{self.fence_max}")  # fmt: skip
        for key in ("max_speed", "speed_margin", "stale_after"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise EnvelopeError(f"{key} must be a positive finite number, got {value!r}")
        if self.speed_margin < 1.0:
            raise EnvelopeError(
                f"speed_margin must be >= 1 (a multiple of max_speed), got {self.speed_margin!r}"
            )

    @property
    def lower(self) -> np.ndarray:
        return np.asarray(self.fence_min, dtype=np.float64)

    @property
    def upper(self) -> np.ndarray:
        return np.asarray(self.fence_max, dtype=np.float64)

    def describe(self) -> str:
        """The fence as 'x in [lo, hi], y in [lo, hi], z in [lo, hi]' (m, task frame)."""
        lo, hi = self.fence_min, self.fence_max
        return ", ".join(f"{axis} in [{lo[i]}, {hi[i]}]" for i, axis in enumerate("xyz"))

    def outside(self, position) -> str | None:
        p = np.asarray(position, dtype=np.float64)
        if not np.all(np.isfinite(p)):
            return f"non-finite position {p.tolist()}"
        if np.any(p < self.lower) or np.any(p > self.upper):
            return f"geofence: position {np.round(p, 2).tolist()} outside {self.fence_min}..{self.fence_max}"
        return None

    def check_start(self, start, platform=(0.0, 0.0, 0.0)) -> np.ndarray:
        """``start`` (m, in the frame where the platform's top centre is at ``platform``) minus
        ``platform``: the start relative to the platform, or EnvelopeError if outside the fence."""
        p = _vector(start, "start") - _vector(platform, "platform")
        if self.outside(p):
            raise EnvelopeError(
                f"start {_vector(start, 'start').tolist()} is {p.tolist()} m from the platform's top "
                f"centre, outside the geofence {self.describe()}: nothing was flown"
            )
        return p

    def policy_speed(self, declared, source: str) -> float:
        try:
            speed = float(declared)
        except (TypeError, ValueError):
            raise EnvelopeError(
                f"{source}: max_horizontal_speed must be a number, got {declared!r}"
            ) from None
        if not (math.isfinite(speed) and speed > 0):
            raise EnvelopeError(
                f"{source}: max_horizontal_speed must be positive and finite, got {declared!r}"
            )
        if speed > self.max_speed:
            raise EnvelopeError(
                f"{source} asks for max_horizontal_speed {speed:g} m/s, above the operator's max speed "
                f"{self.max_speed:g} m/s (valid: (0, {self.max_speed:g}]); raise --max-speed only if "
                f"the vehicle may fly that fast"
            )
        return speed

    def speed_violation(self, velocity) -> str | None:
        speed = float(np.linalg.norm(np.asarray(velocity, dtype=np.float64)))
        if not speed <= self.speed_margin * self.max_speed:
            return f"speed {speed:.2f} m/s above {self.speed_margin * self.max_speed:.2f} m/s"
        return None

    def violation(self, obs, state_age: float) -> str | None:
        """Why the vehicle must be handed back to a hold now, or None."""
        obs = np.asarray(obs, dtype=np.float64)
        if not np.all(np.isfinite(obs)):
            return f"non-finite state {obs.tolist()}"
        if not state_age <= self.stale_after:
            return f"stale state: last pose {state_age:.2f} s old (limit {self.stale_after} s)"
        return self.outside(obs[:3]) or self.speed_violation(obs[3:])

    def limit(self, velocity_sp) -> np.ndarray:
        v = np.asarray(velocity_sp, dtype=np.float64)
        speed = float(np.linalg.norm(v))
        return v * (self.max_speed / speed) if speed > self.max_speed else v

    def velocity_violation(self, position, velocity_sp, dt: float) -> str | None:
        v = np.asarray(velocity_sp, dtype=np.float64)
        ahead = np.asarray(position, dtype=np.float64) + dt * v
        if self.outside(ahead) is None:
            return None
        return (f"geofence: setpoint {np.round(v, 2).tolist()} m/s leads to {np.round(ahead, 2).tolist()} "
                f"within {dt:g} s, outside {self.fence_min}..{self.fence_max}")  # fmt: skip

    def leg(self, origin) -> Leg:
        return Leg(self, _vector(origin, "leg origin"))


@dataclass(frozen=True)
class Leg:
    """The fly-to-start leg from ``origin`` (task frame): ``SafetyEnvelope.leg``."""

    envelope: SafetyEnvelope
    origin: np.ndarray

    def violation(self, position, velocity) -> str | None:
        p = np.asarray(position, dtype=np.float64)
        lo = np.minimum(self.envelope.lower, self.origin - LEG_MARGIN)
        hi = np.maximum(self.envelope.upper, self.origin + LEG_MARGIN)
        if not np.all(np.isfinite(p)):
            return f"non-finite position {p.tolist()}"
        if np.any(p < lo) or np.any(p > hi):
            return (f"geofence (fly-to-start): position {np.round(p, 2).tolist()} outside "
                    f"{np.round(lo, 2).tolist()}..{np.round(hi, 2).tolist()}")  # fmt: skip
        return self.envelope.speed_violation(velocity)

    def setpoint(self, carrot, target, dt: float) -> np.ndarray:
        """The next position setpoint: ``carrot`` moved toward ``target`` by at most max_speed * dt
        (PX4's position controller then flies at about that speed)."""
        c, t = np.asarray(carrot, dtype=np.float64), np.asarray(target, dtype=np.float64)
        gap = t - c
        distance = float(np.linalg.norm(gap))
        step = self.envelope.max_speed * dt
        return t if distance <= step * (1 + 1e-9) else c + gap * (step / distance)  # 1e-9: rounding


class HoldingVehicle(Protocol):
    """What ``hand_back`` needs from a plug's vehicle."""

    def hold_here(self) -> None:
        """Command a position hold where the vehicle is, now (not at the next stream tick)."""

    def confirm_hold(self) -> None:
        """Switch the FCU to its hold mode and wait until it shows it; raise if it does not."""


def hand_back(vehicle: HoldingVehicle, reason: str) -> str:
    """Hold where it is, then the FCU's hold mode, confirmed. Returns ``reason`` (plus why the hold
    was not confirmed, if so: the FCU's own offboard-loss failsafe is then what is left)."""
    try:
        vehicle.hold_here()
        vehicle.confirm_hold()
    except Exception as err:  # noqa: BLE001 (a silent or refusing vehicle: report, never mask the trip)
        return f"{reason}; hold not confirmed: {err}"
    return reason
