"""``uavland ros policy-node POLICY``: fly a policy against any MAVROS vehicle (the paper's "simulation
training, live deployment").

The node flies the vehicle to the start (position setpoints, OFFBOARD, armed: ``RosBackend.reset``),
then runs the policy at 10 Hz on the landing task's observation, sending the task's velocity
setpoints, inside a safety envelope. Anything outside the envelope hands the vehicle back to a
position hold (hover) where it is and stops the policy:

- geofence: a box around the platform, in the task's frame (relative to the platform's top
  centre, m). Default x, y in [-5, 5] (the default starts reach 3 m out), z in [-0.5, 4].
- max speed: commanded velocity setpoints are scaled down to ``max_speed`` (default 3 m/s, the
  task's ``max_horizontal_speed``); a measured speed above ``1.5 * max_speed`` hands back.
- stale or bad state: a pose older than ``stale_after`` (default 0.3 s) before a step, no fresh
  pose within ``STATE_TIMEOUT`` (1.5 s) during one, or a non-finite one hands back;
  so does a non-finite or out-of-range action from the policy, and any ``BackendError``
  (vehicle left OFFBOARD, stopped publishing).

At touchdown (the task's: gear at the platform's height) the node switches to ``AUTO.LAND``
(``--on-touchdown land``, default: PX4 finishes the landing and disarms) or holds position.
It prints one JSON line per episode; exit code 0 when every episode touched down on the
platform, 1 when one did not (time limit, or beside it), 3 when the envelope handed back, 4 when
the vehicle could not be flown at all (no MAVROS, refused OFFBOARD or arming).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import jax
import numpy as np

from uavland.backends.base import BackendError
from uavland.struct import replace
from uavland.task import landing

# The task's functions, compiled once (eager JAX would compile each operation on first use).
_observe = jax.jit(landing.observe)
_start = jax.jit(landing.start)
_setpoint = jax.jit(landing.velocity_setpoint)
_transition = jax.jit(landing.transition)

#: s: the backend's bound on waiting for the vehicle (MAVROS publishes its state at 1 Hz).
STATE_TIMEOUT = 1.5
EXIT_LANDED, EXIT_MISSED, EXIT_SAFETY, EXIT_VEHICLE = 0, 1, 3, 4


@dataclass(frozen=True)
class SafetyEnvelope:
    """Limits the policy flies within; task frame (relative to the platform's top centre), SI units."""

    fence_min: tuple[float, float, float] = (-5.0, -5.0, -0.5)
    fence_max: tuple[float, float, float] = (5.0, 5.0, 4.0)
    max_speed: float = 3.0  # m/s, commanded setpoints are scaled to this
    speed_margin: float = 1.5  # measured speed above margin * max_speed hands back
    stale_after: float = 0.3  # s

    def __post_init__(self):
        lo, hi = np.asarray(self.fence_min, float), np.asarray(self.fence_max, float)
        if (
            lo.shape != (3,)
            or hi.shape != (3,)
            or not np.all(np.isfinite(lo) & np.isfinite(hi))
            or np.any(lo >= hi)
        ):
            raise ValueError(f"geofence needs finite fence_min < fence_max per axis, got {self.fence_min} / "
                             f"{self.fence_max}")  # fmt: skip
        for key in ("max_speed", "speed_margin", "stale_after"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a positive number, got {value!r}")

    def violation(self, obs: np.ndarray, state_age: float) -> str | None:
        """Why the vehicle must be handed back to hover now, or None."""
        obs = np.asarray(obs, dtype=np.float64)
        if not np.all(np.isfinite(obs)):
            return f"non-finite state {obs.tolist()}"
        if state_age > self.stale_after:
            return f"stale state: last pose {state_age:.2f} s old (limit {self.stale_after} s)"
        p, v = obs[:3], obs[3:]
        if np.any(p < self.fence_min) or np.any(p > self.fence_max):
            return f"geofence: position {np.round(p, 2).tolist()} outside {self.fence_min}..{self.fence_max}"
        speed = float(np.linalg.norm(v))
        if speed > self.speed_margin * self.max_speed:
            return f"speed {speed:.2f} m/s above {self.speed_margin * self.max_speed:.2f} m/s"
        return None

    def limit(self, velocity_sp: np.ndarray) -> np.ndarray:
        """The setpoint scaled down (direction kept) to ``max_speed``."""
        v = np.asarray(velocity_sp, dtype=np.float64)
        speed = float(np.linalg.norm(v))
        return v * (self.max_speed / speed) if speed > self.max_speed else v


def load_policy(policy: str, task: landing.LandingParams):
    """(policy, task): 'pd' (the scripted PD baseline) or a training run's directory / policy.npz
    (``uavland.policy.load_policy``), with the task's ``max_horizontal_speed`` the policy was
    trained with (it scales the policy's action into m/s)."""
    if policy == "pd":
        from uavland.baselines import PDLandingController

        return PDLandingController(max_horizontal_speed=task.max_horizontal_speed), task
    try:
        from uavland.policy import load_policy as load
    except ImportError as err:
        raise ValueError(
            f"cannot load {policy!r}: this uavland has no uavland.policy ({err}); use 'pd'"
        ) from err
    loaded = load(policy)
    speed = loaded.meta.get("max_horizontal_speed", task.max_horizontal_speed)
    return loaded, replace(task, max_horizontal_speed=float(speed))


@dataclass
class Flight:
    outcome: str  # "touchdown", "time limit", or "safety: <reason>"
    steps: int
    info: dict

    def as_dict(self) -> dict:
        return {"outcome": self.outcome, "steps": self.steps, **self.info}


def fly_episode(backend, policy, task: landing.LandingParams, envelope: SafetyEnvelope, start,
                on_touchdown: str = "land") -> Flight:  # fmt: skip
    """One landing: fly to ``start`` (task frame), then the policy until touchdown or the time limit."""
    import jax.numpy as jnp

    from uavland.envs.gym_env import check_action
    from uavland.ros import topics

    backend.reset(np.asarray(start, dtype=np.float64))
    position, velocity = backend.read()
    obs = np.asarray(_observe(task, jnp.asarray(position), jnp.asarray(velocity)))
    task_state = _start(task, jnp.asarray(obs))

    def hand_back(reason: str, steps: int) -> Flight:
        here = position.astype(np.float64) + backend.offset  # last good position, local frame
        try:
            backend.hold(here)
        except BackendError as err:  # a silent vehicle: PX4's own offboard-loss failsafe takes over
            reason = f"{reason}; hold not confirmed: {err}"
        return Flight(f"safety: {reason}", steps, {})

    for step in range(task.max_steps):
        reason = envelope.violation(obs, backend.state_age())
        if reason:
            return hand_back(reason, step)
        try:
            action = check_action(np.asarray(policy(obs), dtype=np.float32).reshape(landing.ACTION_SIZE))
        except ValueError as err:
            return hand_back(f"policy output: {err}", step)
        setpoint = envelope.limit(np.asarray(_setpoint(task, jnp.asarray(obs), jnp.asarray(action))))
        try:
            backend.step(setpoint)
            new_position, new_velocity = backend.read()
        except BackendError as err:
            return hand_back(str(err), step)
        position = new_position
        obs = np.asarray(_observe(task, jnp.asarray(new_position), jnp.asarray(new_velocity)))
        task_state, _, terminated, truncated, info = _transition(task, task_state, jnp.asarray(action),
                                                                        jnp.asarray(obs))  # fmt: skip
        info = {k: (bool(v) if np.asarray(v).dtype == bool else float(v)) for k, v in info.items()}
        if bool(terminated):
            if on_touchdown == "land":
                backend.set_mode(topics.LAND)
            else:
                backend.hold(position.astype(np.float64) + backend.offset)
            return Flight("touchdown", step + 1, info)
        if bool(truncated):
            backend.hold(position.astype(np.float64) + backend.offset)
            return Flight("time limit", step + 1, info)
    raise AssertionError("unreachable: the task truncates at max_steps")


def exit_code(flights: list[Flight]) -> int:
    if any(f.outcome.startswith("safety") for f in flights):
        return EXIT_SAFETY
    return EXIT_LANDED if all(f.info.get("landed") for f in flights) else EXIT_MISSED


def main(args) -> int:
    """``uavland ros policy-node`` (arguments: ``uavland.cli.ros_commands``)."""
    from uavland.ros.backend import RosBackend

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    envelope_options = {}
    if args.fence is not None:
        f = args.fence
        envelope_options.update(fence_min=(f[0], f[2], f[4]), fence_max=(f[1], f[3], f[5]))
    if args.max_speed is not None:
        envelope_options["max_speed"] = args.max_speed
    if args.stale_after is not None:
        envelope_options["stale_after"] = args.stale_after
    policy, task = load_policy(args.policy, landing.LandingParams())
    envelope_options.setdefault("max_speed", task.max_horizontal_speed)
    envelope = SafetyEnvelope(**envelope_options)
    # A silent vehicle is handed back within STATE_TIMEOUT s even mid-step (and before each step
    # as soon as its last pose is stale_after old).
    try:
        backend = RosBackend(namespace=args.namespace, clock=args.clock, platform=args.platform,
                             platform_param=args.platform_param, platform_topic=args.platform_topic,
                             stale_after=envelope.stale_after, timeout=STATE_TIMEOUT,
                             node_name="uavland_policy")  # fmt: skip
    except BackendError as err:
        print(f"uavland ros policy-node: {err}", flush=True)
        return EXIT_VEHICLE
    flights = []
    try:
        for episode in range(args.episodes):
            if args.start is not None:
                start = args.start
            else:  # climb or descend to the start altitude where the vehicle is
                backend.connect()
                here, _ = backend.read()
                start = [float(here[0]), float(here[1]), task.start_altitude]
            flight = fly_episode(backend, policy, task, envelope, start, args.on_touchdown)
            flights.append(flight)
            print(json.dumps({"episode": episode, "start": list(start), **flight.as_dict()}), flush=True)
            if flight.outcome.startswith("safety"):
                break
    except BackendError as err:
        print(f"uavland ros policy-node: {err}", flush=True)
        return EXIT_VEHICLE
    finally:
        backend.close()
    return exit_code(flights)
