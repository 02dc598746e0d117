"""``uavland/MovingPlatform-v0`` on a ``Backend`` whose platform moves, one host-side step at a time.

The moving task's step (``uavland.envs.moving.step``) with the vehicle and the platform both the
backend's: the backend reports the platform's top centre and velocity (``read_platform()``, the
task's world frame) after every reset and step, and the observation is taken relative to it. The
backends that do: ``uavland.envs.moving_mujoco.MovingPlatformBackend`` (MuJoCo drives the deck
along ``PlatformMotion``) and ``uavland.backends.ros.moving.MovingPlatformRosBackend`` (the deck's pose from
a topic: a motion-capture system, or ``uavland ros sim-node --platform-trajectory``);
``MovingStepper(batched=True)`` flies a fleet (``uavland.envs.moving_mujoco.evaluate_moving``).

A step (docs/moving.md): the static task's setpoint (``landing.velocity_setpoint``), except beside
the deck once level with it or below, where the vehicle sinks at PX4's MPC_Z_VEL_MAX_DN; the
backend flies it for one control step; the vehicle and the deck are read, observed
(``landing.observe`` with the deck's position and velocity), and scored (``landing.transition``
with the deck's contact rules, ``moving_platform.contact``; the ground is z = 0 of the task's
frame).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from uavland.backends.base import Backend
from uavland.task import landing
from uavland.task import moving_platform as mp
from uavland.task.stepping import Compiled, Stepper, scored
from uavland.vehicle.px4 import PX4Params

#: m/s, PX4's MPC_Z_VEL_MAX_DN: how fast a vehicle beside the deck sinks to the ground (as
#: ``uavland.envs.moving.step``, which reads it from the simulator's ``PX4Params``).
SINK_RATE = PX4Params().z_vel_max_down


@functools.lru_cache(maxsize=16)
def _compiled(task: landing.LandingParams, sink: float, batched: bool) -> Compiled:
    """The moving task's functions for one vehicle or (``batched``) a fleet, compiled once per task
    and sink rate; ``start`` and ``advance`` take what ``MovingStepper.measure`` gives (no
    ``observe``: it needs the deck)."""
    batch = jax.vmap if batched else (lambda fn: fn)

    def start(position, velocity, deck_position, deck_velocity, contact):  # contact: none before a step
        return landing.start(task, landing.observe(task, position, velocity, deck_position, deck_velocity))

    def setpoint(obs, action):
        sp = landing.velocity_setpoint(task, obs, action)
        return sp.at[2].set(jnp.where(mp.falling(task, obs), -sink, sp[2]))

    def advance(state, action, position, velocity, deck_position, deck_velocity, contact):
        obs = landing.observe(task, position, velocity, deck_position, deck_velocity)
        task_obs = scored(task, obs, contact)
        down, on_deck = mp.contact(task, state.obs, task_obs, position[2])
        state, reward, terminated, truncated, info = landing.transition(
            task, state, action, task_obs, down=down, on_deck=on_deck
        )
        return state, obs, reward, terminated, truncated, info

    return Compiled(
        observe=None, start=jax.jit(batch(start)), setpoint=jax.jit(batch(setpoint)),
        advance=jax.jit(batch(advance)),
    )  # fmt: skip


def has_platform(backend) -> bool:
    """Whether ``backend`` reports a moving platform (``read_platform``)."""
    return callable(getattr(backend, "read_platform", None))


class MovingStepper(Stepper):
    """The moving task's episode on one ``backend`` with ``read_platform()`` (with ``batched``, a
    fleet: (n, ...) arrays, as ``Stepper``'s): ``Stepper``'s step (``reset`` / ``setpoint`` /
    ``advance`` / ``step``) with the moving task's functions, reading the deck with the vehicle, so
    ``LandingEnv`` drives either. ``contact_touchdown``: a gear contact with the deck during a step
    (the backend's ``platform_contact``) is a touchdown, as ``Stepper``'s."""

    def __init__(self, task: landing.LandingParams, backend: Backend, sink_rate: float = SINK_RATE,
                 batched: bool = False, contact_touchdown: bool | None = None):  # fmt: skip
        if not has_platform(backend):
            raise ValueError(
                f"uavland/MovingPlatform-v0 needs a backend that reports its platform (read_platform()); "
                f"{type(backend).__name__} does not"
            )
        self.sink_rate = float(sink_rate)
        super().__init__(task, backend, batched=batched, contact_touchdown=contact_touchdown)

    def compile(self, task: landing.LandingParams, batched: bool) -> Compiled:
        return _compiled(task, self.sink_rate, batched)

    def measure(self) -> tuple:
        """``Stepper.measure``'s, with the deck's position and velocity after the vehicle's."""
        position, velocity = self.backend.read()
        deck_position, deck_velocity = self.backend.read_platform()
        contact = jnp.asarray(self.backend.platform_contact) if self.contact_touchdown else None
        floats = (jnp.asarray(x, jnp.float32) for x in (position, velocity, deck_position, deck_velocity))
        return (*floats, contact)


def path_function(motion: mp.PlatformMotion, task: landing.LandingParams) -> Callable[[float], np.ndarray]:
    """The top centre's world position (float64 (3,)) at ``t`` seconds on one of the closed-form
    paths ("line", "circle", "figure-eight"; with heave), from ``task.platform_center`` along
    ``motion.heading``: what a simulator outside JAX (``uavland ros sim-node``) moves its deck by."""
    mp.check_motion(motion, task)
    if motion.trajectory == "random":
        raise ValueError("the 'random' path is drawn step by step: give line, circle or figure-eight")
    origin = jnp.asarray(task.platform_center, jnp.float32)
    heading = jnp.float32(motion.heading)
    at = jax.jit(lambda t: mp.kinematics(motion, origin, heading, t)[0])
    return lambda t: np.asarray(at(jnp.float32(t)), np.float64)
