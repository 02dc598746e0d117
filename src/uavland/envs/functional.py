"""The landing task on the embedded simulator as pure functions (the Gymnax pattern).

``reset(params, key, start)`` and ``step(params, state, action)`` compose the task
(``uavland.task.landing``) with the simulator (``uavland.backends.embedded``). They are what the
Gymnasium shells call under ``jax.jit``, and what the fast training path compiles into its loop
(``jax.vmap`` for many vehicles).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from uavland.backends import embedded
from uavland.struct import pytree_dataclass
from uavland.task import landing


@pytree_dataclass
class EnvParams:
    task: landing.LandingParams = landing.LandingParams()
    sim: embedded.SimParams = embedded.SimParams()


@pytree_dataclass
class EnvState:
    sim: embedded.SimState
    task: landing.TaskState
    obs: jnp.ndarray  # (6,) the last observation


def reset_to(params: EnvParams, start: jnp.ndarray) -> tuple[EnvState, jnp.ndarray]:
    """A new episode with the vehicle hovering at world position ``start``."""
    sim = embedded.hover_at(params.sim, start)
    obs = landing.observe(params.task, sim.position, sim.velocity)
    return EnvState(sim, landing.start(params.task, obs), obs), obs


def reset(params: EnvParams, key: jax.Array) -> tuple[EnvState, jnp.ndarray]:
    """A new episode from the default start distribution."""
    return reset_to(params, landing.sample_start(params.task, key))


def step(params: EnvParams, state: EnvState, action: jnp.ndarray):
    """One agent step: returns ``(state, obs, reward, terminated, truncated, info)``."""
    action = jnp.asarray(action, dtype=jnp.float32)
    setpoint = landing.velocity_setpoint(params.task, state.obs, action)
    sim = embedded.control_step(params.sim, state.sim, setpoint)
    obs = landing.observe(params.task, sim.position, sim.velocity)
    task, reward, terminated, truncated, info = landing.transition(params.task, state.task, action, obs)
    return EnvState(sim, task, obs), obs, reward, terminated, truncated, info
