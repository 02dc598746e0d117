"""The landing task on a ``Backend``, one host-side step at a time: the only way an episode
advances on a vehicle outside the embedded simulator's compiled path, as Brax's
``PipelineEnv.pipeline_step`` is the only way its physics does.

Used by the Gymnasium env on any other backend (``uavland.envs.gym_env``), the policy nodes
(``uavland.backends.ros.policy_node``, which the MAVLink node shares) and the evaluation on MuJoCo or any
backend (``uavland.transfer``). A step (docs/spec.md, section 1):

1. ``setpoint``: the task's velocity setpoint for the agent's action (``landing.velocity_setpoint``);
   a caller may change it before it is flown (a policy node's safety envelope scales it);
2. ``advance``: the backend holds it for one control step (``Backend.step``), the vehicle's position
   and velocity are read back (``Backend.read``), observed (``landing.observe``) and scored
   (``landing.transition``), and everything the step gives comes back to the host at once: for one
   vehicle as numpy and Python scalars (what a Gymnasium env returns), for a fleet as numpy arrays.

The task's functions are compiled once per task, its parameters constants of the compiled code.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from uavland.backends.base import Backend
from uavland.task import landing


class Transition(NamedTuple):
    """What one step gives, on the host (a fleet's: each an array over its vehicles)."""

    #: The task's state after the step (device arrays); the next step starts from it.
    state: landing.TaskState
    obs: np.ndarray  # the vehicle's observation after the step (eq. 1)
    reward: Any  # float (a fleet's: array)
    terminated: Any  # bool
    truncated: Any  # bool
    info: dict  # the task's measures: Python bool / float (a fleet's: arrays)


def scored(task: landing.LandingParams, obs, contact):
    """The observation the task scores: ``obs``, or with ``contact`` (a gear contact the backend
    saw during the step) a touchdown even while the body origin is still above the touchdown
    height (a tilted vehicle striking the platform with one foot). ``contact`` None: ``obs``."""
    if contact is None:
        return obs
    return obs.at[2].set(jnp.where(contact, jnp.minimum(obs[2], task.gear_height), obs[2]))


def _observe_and_transition(task: landing.LandingParams, state, action, position, velocity, contact):
    """``landing.observe`` then ``landing.transition`` of the ``scored`` observation; the
    observation returned is the vehicle's own either way."""
    obs = landing.observe(task, position, velocity)
    state, reward, terminated, truncated, info = landing.transition(
        task, state, action, scored(task, obs, contact)
    )
    return state, obs, reward, terminated, truncated, info


class Compiled(NamedTuple):
    """A task's step functions, compiled (``Stepper.compile``): what ``Stepper`` calls."""

    #: (position, velocity) -> the observation (eq. 1); None where it needs more (a moving deck).
    observe: Callable | None
    #: (*measure()) -> the task's state at an episode's start (its ``obs`` the first observation).
    start: Callable
    #: (obs, action) -> the world-frame velocity setpoint, m/s.
    setpoint: Callable
    #: (state, action, *measure()) -> (state, obs, reward, terminated, truncated, info).
    advance: Callable


@functools.lru_cache(maxsize=16)
def _compiled(task: landing.LandingParams, batched: bool) -> Compiled:
    """The task's functions for one vehicle or (``batched``) a fleet, compiled once per task. Each
    of ``start`` and ``advance`` takes what ``Stepper.measure`` gives."""
    batch = jax.vmap if batched else (lambda fn: fn)

    def start(position, velocity, contact):  # contact: none before the first step
        return landing.start(task, landing.observe(task, position, velocity))

    return Compiled(
        observe=jax.jit(batch(functools.partial(landing.observe, task))),
        start=jax.jit(batch(start)),
        setpoint=jax.jit(batch(functools.partial(landing.velocity_setpoint, task))),
        advance=jax.jit(batch(functools.partial(_observe_and_transition, task))),
    )


def python_info(info: dict) -> dict:
    """One vehicle's info as Python scalars: bool for flags, float for measures."""
    return {k: (bool(v) if np.asarray(v).dtype == bool else float(v)) for k, v in info.items()}


def counts_contact(backend) -> bool:
    """Whether a foot's contact with the platform on ``backend`` is a touchdown: where the
    backend's platform is solid (MuJoCo's ``platform_collision``). ``Stepper``'s default, so the
    Gymnasium envs and the fleet evaluators (``transfer.evaluate_on_backend``, the moving task's
    ``evaluate_moving``) count it alike."""
    return bool(getattr(backend, "platform_collision", False))


class Stepper:
    """The landing task's episode on ``backend`` (a ``Backend``; with ``batched``, a fleet: a
    backend whose ``reset``, ``step`` and ``read`` take and give (n, ...) arrays, such as
    ``uavland.backends.mujoco.MujocoFleet``). Holds no episode state: ``reset``/``start`` give the
    task's state, ``advance``/``step`` take it and give the next one (``Transition.state``).

    ``contact_touchdown``: a gear contact with the platform during a step (the backend's
    ``platform_contact``) is a touchdown; default (None): where the platform is solid
    (``counts_contact``: MuJoCo with ``platform_collision``).

    A task of its own on the same path overrides ``compile`` (its ``Compiled`` functions) and
    ``measure`` (what they read from the backend)."""

    compile = staticmethod(_compiled)

    def __init__(self, task: landing.LandingParams, backend: Backend, batched: bool = False,
                 contact_touchdown: bool | None = None):  # fmt: skip
        self.task, self.backend, self.batched = task, backend, batched
        self.contact_touchdown = counts_contact(backend) if contact_touchdown is None else contact_touchdown
        self._f = self.compile(task, batched)

    def measure(self) -> tuple:
        """What the task reads from the backend after a reset or a step: the vehicle's position and
        velocity, and (``contact_touchdown``) whether its feet touched the platform, else None."""
        position, velocity = self.backend.read()
        contact = jnp.asarray(self.backend.platform_contact) if self.contact_touchdown else None
        return jnp.asarray(position), jnp.asarray(velocity), contact

    def reset(self, start, **options) -> tuple[landing.TaskState, np.ndarray]:
        """A new episode with the vehicle hovering at world position ``start`` (``Backend.reset``,
        with the backend's own ``options``): the task's state and the first observation."""
        self.backend.reset(start, **options)
        return self.start()

    def start(self) -> tuple[landing.TaskState, np.ndarray]:
        """A new episode from where the vehicle is now (after the caller's own reset)."""
        state = self._f.start(*self.measure())
        return state, np.asarray(state.obs)

    def observe(self, position, velocity) -> np.ndarray:
        """The observation of a vehicle at ``position`` with ``velocity`` (world, m, m/s)."""
        position, velocity = jnp.asarray(position, jnp.float32), jnp.asarray(velocity, jnp.float32)
        return np.asarray(self._f.observe(position, velocity))

    def setpoint(self, obs, action) -> np.ndarray:
        """The world-frame velocity setpoint (m/s) for ``action`` at ``obs`` (the observation the
        agent acted on)."""
        obs, action = jnp.asarray(obs, jnp.float32), jnp.asarray(action, jnp.float32)
        return np.asarray(self._f.setpoint(obs, action))

    def advance(self, state: landing.TaskState, action, setpoint, **step_options) -> Transition:
        """Fly ``setpoint`` for one control step (``Backend.step(setpoint, **step_options)``: e.g. a
        fleet's ``external_force``), then observe and score the step of ``action``."""
        self.backend.step(setpoint, **step_options)
        state, *out = self._f.advance(state, jnp.asarray(action, jnp.float32), *self.measure())
        obs, reward, terminated, truncated, info = jax.device_get(out)
        if self.batched:
            info = {k: np.asarray(v) for k, v in info.items()}
            return Transition(state, np.asarray(obs), *map(np.asarray, (reward, terminated, truncated)), info)
        return Transition(state, np.asarray(obs), float(reward), bool(terminated), bool(truncated),
                          python_info(info))  # fmt: skip

    def step(self, state: landing.TaskState, action, **step_options) -> Transition:
        """``advance`` with the task's setpoint for ``action`` at the state's observation."""
        return self.advance(state, action, self.setpoint(state.obs, action), **step_options)
