"""``uavland/MovingPlatform-v0`` on MuJoCo: the task flown on ``MovingPlatformFleet``.

``evaluate_moving`` flies the moving task on a fleet, each step the task's one host-side step on a
backend (``uavland.task.moving_stepping.MovingStepper``, batched; as the Gymnasium env flies one
vehicle, with ``uavland.envs.moving``'s rules: the relative observation, the deck's contact and
fall rules, ``landing.transition``), the platform's path drawn from each start as
``moving.reset_to`` draws it without a key: from the same starts, the embedded simulator and MuJoCo
fly the same platform paths.
``MovingPlatformBackend`` is one vehicle over its platform behind the ``Backend`` interface, plus
``read_platform``: ``gymnasium.make("uavland/MovingPlatform-v0", backend="mujoco")``.
Needs the ``mujoco`` extra.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from uavland.backends.embedded import SimParams
from uavland.backends.mujoco.moving import MovingPlatformFleet
from uavland.backends.mujoco.sim import MujocoFleet, OneVehicle
from uavland.envs import moving
from uavland.evaluation import Episodes
from uavland.task import landing
from uavland.task import moving_platform as mp
from uavland.task.moving_stepping import MovingStepper

#: Seconds filmed after a touchdown by ``film`` (the deck moves on, carrying a landed vehicle).
CARRY_SECONDS = 1.5


class _Decks(NamedTuple):
    """The decks' functions over a batch of vehicles, compiled (``_decks``)."""

    #: (starts) -> each deck's ``PlatformState`` at the start of an episode from there.
    start: Callable
    #: (decks) -> the decks one control step on.
    advance: Callable
    #: (positions, velocities, deck positions, deck velocities) -> the observations (eq. 1).
    observe: Callable


@functools.lru_cache(maxsize=8)
def _decks(task: landing.LandingParams, motion: mp.PlatformMotion, control_dt: float) -> _Decks:
    """The decks' paths (``uavland.envs.moving``'s) and the observation relative to them."""

    def start(start_position):  # moving.reset_to without a key: the path from the start's bits
        return mp.start(motion, task, jax.random.fold_in(moving.start_key(start_position), 0))

    return _Decks(
        start=jax.jit(jax.vmap(start)),
        advance=jax.jit(jax.vmap(lambda d: mp.advance(motion, task, d, control_dt))),
        observe=jax.jit(jax.vmap(lambda p, v, dp, dv: landing.observe(task, p, v, dp, dv))),
    )


class _DrivenFleet:
    """``fleet`` with its decks driven along their paths (``_decks``), each drawn from its
    vehicle's start at ``reset``: the batched ``Backend`` interface ((n, ...) arrays) plus
    ``read_platform`` (the decks as the task has them: their ``PlatformState``, float32), what
    ``MovingStepper(batched=True)`` flies."""

    def __init__(self, fleet: MovingPlatformFleet, decks: _Decks):
        self.fleet, self._f, self.control_dt = fleet, decks, fleet.control_dt
        #: The decks' ``PlatformState`` (batched); None before the first reset.
        self.deck = None

    def reset(self, starts, **options) -> None:
        self.deck = self._f.start(jnp.asarray(starts, jnp.float32))
        self.fleet.reset(starts, platforms=self._platforms(), **options)

    def step(self, setpoints, **options) -> None:
        if self.deck is None:
            raise RuntimeError("call reset() before step()")
        self.deck = self._f.advance(self.deck)
        self.fleet.step(setpoints, platforms=self._platforms(), **options)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.fleet.read()

    def read_platform(self):
        return self.deck.position, self.deck.velocity

    @property
    def platform_collision(self) -> bool:
        return self.fleet.platform_collision

    @property
    def platform_contact(self) -> np.ndarray:
        return self.fleet.platform_contact

    def _platforms(self):
        return np.asarray(self.deck.position, np.float64), np.asarray(self.deck.velocity, np.float64)


def evaluate_moving(
    policy: Callable,
    fleet: MovingPlatformFleet,
    starts,
    motion: mp.PlatformMotion | None = None,
    task: landing.LandingParams | None = None,
    record_trajectory: bool = False,
    on_substep: Callable[[MujocoFleet], None] | None = None,
    carry_steps: int = 0,
):
    """Fly one episode of the moving task from each world start (n, 3) on ``fleet`` and return
    ``Episodes`` (and, if ``record_trajectory``, the true observations relative to each deck,
    (steps + 1, n, 6), and the decks' world positions, (steps + 1, n, 3), the ``carry_steps``
    included; steps is the longest chunk's, and a chunk of ``fleet.n`` episodes that ended sooner
    holds its last row).

    ``policy`` maps observations (k, 6) to actions (k, 2); one with ``uses_platform_velocity``
    (``baselines.TrackingController``) also gets the platforms' world velocities (k, 3).
    Episodes end as on the embedded simulator (``uavland.envs.moving.step``); with the fleet's
    ``platform_collision`` a foot's contact with the deck is a touchdown too (as
    ``transfer.evaluate_on_backend``). ``carry_steps``: after every episode has ended, this many
    more control steps with the decks moving on, disarmed if every vehicle touched down (PX4's
    land detector disarms on the ground), else holding zero velocity: a vehicle that landed
    rides the deck (``uavland render`` films it)."""
    if not isinstance(fleet, MovingPlatformFleet):
        raise ValueError(f"the moving task needs a MovingPlatformFleet, got {type(fleet).__name__}")
    task = task or landing.LandingParams()
    motion = mp.check_motion(motion or mp.PlatformMotion(), task)
    if (task.platform, task.gear_height) != (fleet.platform, fleet.gear_height):
        raise ValueError(
            "the task's platform and gear differ from the fleet's scene: build it for the task, "
            "MovingPlatformFleet(n, platform=task.platform, gear_height=task.gear_height)"
        )
    if not (isinstance(carry_steps, int) and carry_steps >= 0):
        raise ValueError(f"carry_steps must be an int >= 0, got {carry_steps!r}")
    starts = np.asarray(starts, np.float64)
    if starts.ndim != 2 or starts.shape[1] != 3 or not np.all(np.isfinite(starts)):
        raise ValueError(f"starts must be a finite (n, 3) array of world positions, got shape {starts.shape}")
    chunks = [
        _fly(policy, fleet, starts[i : i + fleet.n], task, motion, on_substep, carry_steps)
        for i in range(0, len(starts), fleet.n)
    ]
    episodes = jax.tree.map(lambda *parts: np.concatenate(parts), *[c[0] for c in chunks])
    if not record_trajectory:
        return episodes
    # Chunks end when their own episodes do: one that ended sooner holds its last row (as
    # transfer.evaluate_on_backend holds a flight after its end), so the chunks line up.
    rows = max(len(c[1]) for c in chunks)
    held = lambda x: np.concatenate([x, np.repeat(x[-1:], rows - len(x), axis=0)])  # noqa: E731
    return (
        episodes,
        np.concatenate([held(c[1]) for c in chunks], axis=1),
        np.concatenate([held(c[2]) for c in chunks], axis=1),
    )


def _fly(policy, fleet: MovingPlatformFleet, starts, task, motion, on_substep, carry_steps: int):
    """One chunk of at most ``fleet.n`` episodes side by side, each step ``MovingStepper``'s (as
    the Gymnasium env flies one); finished episodes keep flying but their measures are frozen at
    the step they ended (as ``transfer.evaluate_on_backend``'s)."""
    n, k = fleet.n, len(starts)
    if k < n:  # pad the last chunk with copies of its first start; dropped afterwards
        starts = np.concatenate([starts, np.repeat(starts[:1], n - k, axis=0)])
    f = _decks(task, motion, fleet.control_dt)
    driven = _DrivenFleet(fleet, f)
    # With the deck colliding, a foot on it is a touchdown (stepping.counts_contact).
    stepper = MovingStepper(task, driven, sink_rate=fleet.sim.px4.z_vel_max_down, batched=True)
    fleet.set_vehicles([fleet.sim.iris] * n)
    state, obs = stepper.reset(starts)
    feed_forward = getattr(policy, "uses_platform_velocity", False)
    done = np.zeros(n, bool)
    touched = np.zeros(n, bool)
    total = np.zeros(n)
    end: dict[str, np.ndarray] = {}
    trajectory, decks = [obs], [np.asarray(driven.deck.position)]
    step_kw = {} if on_substep is None else {"on_substep": on_substep}
    for _ in range(task.max_steps):
        if feed_forward:
            raw = policy(obs, np.asarray(driven.deck.velocity))
        else:
            raw = policy(obs)
        action = jnp.clip(jnp.asarray(raw, jnp.float32).reshape(n, 2), -1.0, 1.0)
        # The setpoint at the true observation (a contact's touchdown is the task's, not the agent's).
        state, obs, reward, terminated, truncated, info = stepper.advance(
            state, action, stepper.setpoint(obs, action), **step_kw
        )
        info = {**info, "length": np.asarray(state.step)}
        for name, value in info.items():
            end[name] = np.where(done, end.get(name, value), value)
        total += np.where(done, 0.0, reward)
        done = done | terminated | truncated
        touched = touched | info["touchdown"]
        trajectory.append(obs)
        decks.append(np.asarray(driven.deck.position))
        if done.all():
            break
    armed = not touched.all()
    for _ in range(carry_steps):  # the decks move on; landed vehicles ride them
        driven.step(np.zeros((n, 3)), armed=armed, **step_kw)
        position, velocity = driven.read()
        trajectory.append(
            np.asarray(f.observe(jnp.asarray(position), jnp.asarray(velocity), *driven.read_platform()))
        )
        decks.append(np.asarray(driven.deck.position))
    episodes = Episodes(
        total.astype(np.float32), end["length"], end["touchdown"], end["landed"], end["red_zone"],
        end["touchdown_speed"], end["distance_to_center"],
    )  # fmt: skip
    return jax.tree.map(lambda x: x[:k], episodes), np.stack(trajectory)[:, :k], np.stack(decks)[:, :k]


def evaluate_moving_on_mujoco(
    policies: dict[str, Callable],
    starts,
    motion: mp.PlatformMotion | None = None,
    task: landing.LandingParams | None = None,
    vehicles: int = 100,
) -> dict[str, dict[str, float]]:
    """Each policy's measures (docs/spec.md, section 5) on the moving task on MuJoCo, from the
    same starts (flown ``vehicles`` at a time) and platform paths for every policy."""
    from uavland.evaluation import summarize

    task = task or landing.LandingParams()
    starts = np.asarray(starts)
    fleet = MovingPlatformFleet(
        min(vehicles, len(starts)), platform=task.platform, gear_height=task.gear_height
    )
    return {name: summarize(evaluate_moving(p, fleet, starts, motion, task)) for name, p in policies.items()}


class MovingPlatformBackend(OneVehicle):
    """One iris over its moving platform on MuJoCo, behind the ``Backend`` interface and
    ``read_platform`` (what ``MovingPlatformEnv`` reads with any backend). At every ``reset`` the
    platform's path is drawn from the start as ``moving.reset_to`` draws it without a key, so an
    episode from a start flies the embedded simulator's platform path from that start.

    Options: ``motion`` (a ``PlatformMotion``), ``platform_collision`` (default True: the
    moving deck is real), ``sim``, ``task``."""

    def __init__(self, motion: mp.PlatformMotion | None = None, platform_collision: bool = True,
                 sim: SimParams | None = None, task: landing.LandingParams | None = None):  # fmt: skip
        #: The task flown (its platform and gear height the scene's).
        self.task = task or landing.LandingParams()
        self.fleet = MovingPlatformFleet(
            1, sim=sim, platform=self.task.platform, gear_height=self.task.gear_height,
            platform_collision=platform_collision,
        )  # fmt: skip
        self.motion = mp.check_motion(motion or mp.PlatformMotion(), self.task)
        self.control_dt = self.fleet.control_dt
        self._driven = _DrivenFleet(self.fleet, _decks(self.task, self.motion, self.control_dt))

    def reset(self, position, motors_running: bool = True) -> None:
        self._driven.reset(np.asarray(position, np.float64)[None], motors_running=motors_running)

    def step(self, velocity_setpoint, armed: bool = True, external_force=None) -> None:
        force = None if external_force is None else np.asarray(external_force)[None]
        self._driven.step(np.asarray(velocity_setpoint)[None], armed=armed, external_force=force)

    def read_platform(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and velocity (m/s) of the platform's top centre now, float32."""
        position, velocity = self.fleet.read_platforms()
        return position[0], velocity[0]


def film(
    motion: mp.PlatformMotion | None = None,
    task: landing.LandingParams | None = None,
    carry_seconds: float = CARRY_SECONDS,
) -> Callable:
    """The ``fly`` of ``uavland.backends.mujoco.render.render_landings`` for the moving task: an
    episode of ``task`` (default ``LandingParams()``) on ``motion``'s path, filmed
    ``carry_seconds`` on after it ends (a landed vehicle riding the deck), on a fleet built for
    the task's platform and gear height."""
    task = task or landing.LandingParams()

    def fly(policy, fleet: MujocoFleet, start, on_substep):
        carry = round(carry_seconds / fleet.control_dt)
        return evaluate_moving(policy, fleet, start, motion, task, on_substep=on_substep, carry_steps=carry)

    return fly
