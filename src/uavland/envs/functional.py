"""The landing task on the embedded simulator as pure functions (the Gymnax pattern).

``reset(params, key)``, ``reset_to(params, start)`` and ``step(params, state, action)`` compose
the task (``uavland.task.landing``) with the simulator (``uavland.backends.embedded``). They are
what the Gymnasium shells call under ``jax.jit``, and what the fast training path compiles into
its loop (``jax.vmap`` for many vehicles).

``EnvParams.randomization`` (``uavland.task.randomization``; off by default) draws each episode's
vehicle and wind at reset and adds sensor noise and gusts at every step. Off, the state carries
no episode conditions and every result is exactly the nominal one.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from uavland.backends import embedded
from uavland.struct import pytree_dataclass, replace
from uavland.task import landing
from uavland.task import randomization as dr


@pytree_dataclass(static=("randomization",))
class EnvParams:
    task: landing.LandingParams = landing.LandingParams()
    sim: embedded.SimParams = embedded.SimParams()
    #: Per-episode domain randomisation (static: it decides which draws are compiled in).
    randomization: dr.Randomization = dr.OFF


@pytree_dataclass
class EnvState:
    sim: embedded.SimState
    task: landing.TaskState
    obs: jnp.ndarray  # (6,) the last observation the agent saw (with sensor noise, if randomised)
    #: The episode's vehicle, wind and per-step key; None when randomisation is off.
    conditions: dr.EpisodeConditions | None = None


def _episode_sim(params: EnvParams, conditions: dr.EpisodeConditions | None) -> embedded.SimParams:
    """The simulator's parameters for this episode: its own vehicle where that is randomised."""
    if conditions is None or not params.randomization.vehicle:
        return params.sim
    return replace(params.sim, iris=conditions.iris)


def reset_to(
    params: EnvParams, start: jnp.ndarray, key: jax.Array | None = None
) -> tuple[EnvState, jnp.ndarray]:
    """A new episode with the vehicle hovering at world position ``start``.

    ``key`` draws the episode's conditions; it is needed (and only used) when
    ``params.randomization`` is on."""
    conditions = None
    if params.randomization.enabled:
        if key is None:
            raise ValueError("params.randomization is on: pass key= to reset_to (or use reset(params, key))")
        conditions = dr.sample_episode(params.randomization, params.sim.iris, key)
    sim = embedded.hover_at(_episode_sim(params, conditions), start)
    obs = landing.observe(params.task, sim.position, sim.velocity)
    return EnvState(sim, landing.start(params.task, obs), obs, conditions), obs


def reset(params: EnvParams, key: jax.Array) -> tuple[EnvState, jnp.ndarray]:
    """A new episode from the default start distribution."""
    start = landing.sample_start(params.task, key)
    if not params.randomization.enabled:
        return reset_to(params, start)
    return reset_to(params, start, jax.random.fold_in(key, 1))


def step(params: EnvParams, state: EnvState, action: jnp.ndarray):
    """One agent step: returns ``(state, obs, reward, terminated, truncated, info)``."""
    action = jnp.asarray(action, dtype=jnp.float32)
    setpoint = landing.velocity_setpoint(params.task, state.obs, action)
    conditions, noise, force = state.conditions, None, None
    if conditions is not None:
        force = dr.external_force(conditions)
        conditions, noise = dr.advance(params.randomization, conditions, params.sim.control_dt)
    sim = embedded.control_step(_episode_sim(params, conditions), state.sim, setpoint, external_force=force)
    obs = landing.observe(params.task, sim.position, sim.velocity)
    task, reward, terminated, truncated, info = landing.transition(params.task, state.task, action, obs)
    if noise is not None:
        obs = obs + noise  # the agent's view; reward and touchdown above use the true state
    return EnvState(sim, task, obs, conditions), obs, reward, terminated, truncated, info
