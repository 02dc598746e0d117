"""``uavland ros policy-node POLICY``: fly a policy against any MAVROS vehicle (the paper's "simulation
training, live deployment").

The node flies the vehicle to the start (``RosBackend.reset`` with the envelope's leg: a position
setpoint moving at no more than the operator's max speed, OFFBOARD, armed), then runs the policy
at 10 Hz on the landing task's observation, sending the task's velocity setpoints, inside the
safety envelope of ``uavland.safety`` (shared with every plug; its limits and defaults are there):

- a start outside the geofence, or a policy file whose ``max_horizontal_speed`` is above the
  operator's ``--max-speed`` (default 3 m/s), is refused before anything moves (exit code 2);
- on the leg to the start: the box spanned by the fence and where the vehicle began, and the
  measured-speed limit; during the policy: the fence, a velocity setpoint that would leave it
  within one step, commanded speed scaled to ``max_speed``, measured speed above
  ``1.5 * max_speed``, a pose older than ``stale_after`` before a step or none within
  ``STATE_TIMEOUT`` (1.5 s) during one, non-finite state or action, any ``BackendError``.

Any violation hands back (``uavland.safety.hand_back``): a position hold where the vehicle is,
sent at once, then PX4's Hold mode (``AUTO.LOITER``), confirmed; the node then stops. Every exit
(the last episode, an error, Ctrl-C) does the same unless the vehicle is landing or disarmed.

At touchdown (the task's: gear at the platform's height) the node switches to ``AUTO.LAND``
(``--on-touchdown land``, default: PX4 finishes the landing and disarms) or holds position.
It prints one JSON line per episode; exit code 0 when every episode touched down on the
platform, 1 when one did not (time limit, or beside it), 3 when the envelope handed back, 4 when
the vehicle could not be flown at all (no MAVROS, refused OFFBOARD or arming), 130 on Ctrl-C.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from uavland.backends.base import EXIT_VEHICLE, BackendError
from uavland.safety import EnvelopeTrip, SafetyEnvelope, hand_back
from uavland.struct import replace
from uavland.task import landing, stepping

#: s: the backend's bound on waiting for the vehicle (MAVROS publishes its state at 1 Hz).
STATE_TIMEOUT = 1.5
EXIT_LANDED, EXIT_MISSED, EXIT_SAFETY, EXIT_INTERRUPTED = 0, 1, 3, 130


def load_policy(policy: str, task: landing.LandingParams, envelope: SafetyEnvelope):
    """(policy, task): 'pd' (the scripted PD baseline, at no more than the envelope's speed) or a
    training run's directory / policy.npz (``uavland.policy.load_policy``), with the task's
    ``max_horizontal_speed`` the policy was trained with (it scales the policy's action into m/s).
    A file asking for more than the operator's ``envelope.max_speed`` is refused (EnvelopeError)."""
    if policy == "pd":
        from uavland.baselines import PDLandingController

        speed = min(task.max_horizontal_speed, envelope.max_speed)
        return PDLandingController(max_horizontal_speed=speed), replace(task, max_horizontal_speed=speed)
    try:
        from uavland.policy import load_policy as load
    except ImportError as err:
        raise ValueError(
            f"cannot load {policy!r}: this uavland has no uavland.policy ({err}); use 'pd'"
        ) from err
    loaded = load(policy)
    declared = loaded.meta.get("max_horizontal_speed", task.max_horizontal_speed)
    speed = envelope.policy_speed(declared, f"policy {policy!r}")
    return loaded, replace(task, max_horizontal_speed=speed)


@dataclass
class Flight:
    outcome: str  # "touchdown", "time limit", or "safety: <reason>"
    steps: int
    info: dict

    def as_dict(self) -> dict:
        return {"outcome": self.outcome, "steps": self.steps, **self.info}


def fly_episode(backend, policy, task: landing.LandingParams, envelope: SafetyEnvelope, start,
                on_touchdown: str = "land") -> Flight:  # fmt: skip
    """One landing: fly to ``start`` (the task's world frame; refused with ``EnvelopeError`` before
    anything moves if it is outside the fence, which is relative to the platform's top centre),
    then the policy until touchdown or the time limit. Any envelope violation, on the way to the
    start or during the policy, hands back (``uavland.safety.hand_back``: a hold where the vehicle
    is, then PX4's Hold mode, confirmed)."""
    from uavland.backends.ros import topics
    from uavland.envs.gym_env import check_action

    center = np.asarray(task.platform_center, dtype=np.float64)
    envelope.check_start(start, center)
    backend.connect()
    here, _ = backend.read()
    try:
        backend.reset(np.asarray(start, dtype=np.float64), leg=envelope.leg(here - center))
    except EnvelopeTrip as trip:
        return Flight(f"safety: {hand_back(backend, str(trip))}", 0, {})
    stepper = stepping.Stepper(task, backend)
    task_state, obs = stepper.start()
    for step in range(task.max_steps):
        reason = envelope.violation(obs, backend.state_age())
        if reason:
            return Flight(f"safety: {hand_back(backend, reason)}", step, {})
        try:
            action = check_action(np.asarray(policy(obs), dtype=np.float32).reshape(landing.ACTION_SIZE))
        except ValueError as err:
            return Flight(f"safety: {hand_back(backend, f'policy output: {err}')}", step, {})
        setpoint = envelope.limit(stepper.setpoint(obs, action))
        reason = envelope.velocity_violation(obs[:3], setpoint, backend.control_dt)
        if reason:
            return Flight(f"safety: {hand_back(backend, reason)}", step, {})
        try:
            task_state, obs, _, terminated, truncated, info = stepper.advance(task_state, action, setpoint)
        except BackendError as err:
            return Flight(f"safety: {hand_back(backend, str(err))}", step, {})
        if terminated:
            if on_touchdown == "land":
                backend.set_mode(topics.LAND)
            else:
                backend.hold_here()
            return Flight("touchdown", step + 1, info)
        if truncated:
            backend.hold_here()
            return Flight("time limit", step + 1, info)
    raise AssertionError("unreachable: the task truncates at max_steps")


def fly_session(backend, policy, task: landing.LandingParams, envelope: SafetyEnvelope, start,
                episodes: int, on_touchdown: str, log, name: str) -> int:
    """A policy node's flights on any backend: ``episodes`` landings from ``start`` (None: the
    start altitude above where the vehicle is), one JSON line each through ``log``, stopping at a
    safety hand-back; a lost vehicle or Ctrl-C ends it. Every exit leaves the vehicle holding (or
    landing): closing the stream must never leave a last velocity setpoint flying until PX4's
    offboard-loss timeout. Returns the exit code."""
    flights, code = [], None
    try:
        for episode in range(episodes):
            here_start = start
            if here_start is None:  # climb or descend to the start altitude where the vehicle is
                backend.connect()
                here, _ = backend.read()
                here_start = [float(here[0]), float(here[1]), task.start_altitude]
            flight = fly_episode(backend, policy, task, envelope, here_start, on_touchdown)
            flights.append(flight)
            log(json.dumps({"episode": episode, "start": list(here_start), **flight.as_dict()}))
            if flight.outcome.startswith("safety"):
                break
    except BackendError as err:
        log(f"{name}: {err}")
        code = EXIT_VEHICLE
    except KeyboardInterrupt:
        log(f"{name}: interrupted: handing back to a hold")
        code = EXIT_INTERRUPTED
    finally:
        try:
            reason = hand_back(backend, "policy node stopped")
            if "not confirmed" in reason:
                log(f"{name}: {reason}")
        finally:
            backend.close()
    return code if code is not None else exit_code(flights)


def exit_code(flights: list[Flight]) -> int:
    if any(f.outcome.startswith("safety") for f in flights):
        return EXIT_SAFETY
    return EXIT_LANDED if all(f.info.get("landed") for f in flights) else EXIT_MISSED


def envelope_from_args(args) -> SafetyEnvelope:
    """The operator's envelope: the command line's limits over ``uavland.safety``'s defaults."""
    options = {}
    if args.fence is not None:
        f = args.fence
        options.update(fence_min=(f[0], f[2], f[4]), fence_max=(f[1], f[3], f[5]))
    if args.max_speed is not None:
        options["max_speed"] = args.max_speed
    if args.stale_after is not None:
        options["stale_after"] = args.stale_after
    return SafetyEnvelope(**options)


def run(args, open_backend, name: str, log) -> int:
    """A policy node (ROS, MAVLink) from its command line: the envelope, the policy and the start
    checked before anything connects or moves, then ``open_backend(envelope)`` (a vehicle that
    cannot be opened is ``EXIT_VEHICLE``) and the flights (``fly_session``)."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    envelope = envelope_from_args(args)
    policy, task = load_policy(args.policy, landing.LandingParams(), envelope)
    if args.start is not None:
        envelope.check_start(args.start, task.platform_center)  # before anything connects or moves
    try:
        backend = open_backend(envelope)
    except BackendError as err:
        log(f"{name}: {err}")
        return EXIT_VEHICLE
    return fly_session(backend, policy, task, envelope, args.start, args.episodes, args.on_touchdown,
                       log=log, name=name)  # fmt: skip


def main(args) -> int:
    """``uavland ros policy-node`` (arguments: ``uavland.cli.ros_commands``)."""
    from uavland.backends.ros.backend import RosBackend

    def open_backend(envelope: SafetyEnvelope) -> RosBackend:
        # A silent vehicle is handed back within STATE_TIMEOUT s even mid-step (and before each step
        # as soon as its last pose is stale_after old).
        return RosBackend(namespace=args.namespace, clock=args.clock, reset="fly", platform=args.platform,
                          platform_param=args.platform_param, platform_topic=args.platform_topic,
                          stale_after=envelope.stale_after, timeout=STATE_TIMEOUT,
                          node_name="uavland_policy")  # fmt: skip

    return run(args, open_backend, "uavland ros policy-node", log=lambda text: print(text, flush=True))
