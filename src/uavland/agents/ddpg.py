"""DDPG (Lillicrap et al. 2016), as in the paper's section 3.4, eqs. 5-9."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from uavland.agents import common, networks
from uavland.agents.config import DDPGConfig
from uavland.agents.replay import Batch
from uavland.struct import pytree_dataclass


@pytree_dataclass
class State:
    actor: list  # mu
    actor_target: list  # mu'
    critics: list  # Q, stacked (1, ...)
    critics_target: list  # Q'
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    updates: jnp.ndarray  # () int32


class Optimizers(NamedTuple):
    actor: optax.GradientTransformation
    critic: optax.GradientTransformation  # one for the stacked critics


def optimizers(config: DDPGConfig) -> Optimizers:
    """Each network's optimiser, built from the config here only (``init`` and ``update`` both
    use these; TD3 too)."""
    return Optimizers(actor=common.adam(config.actor_lr), critic=common.adam(config.critic_lr))


def init(config: DDPGConfig, key: jax.Array, obs_size: int, action_size: int, n_critics: int = 1) -> State:
    """Actor and ``n_critics`` critics (TD3 reuses this with its twin critics), targets equal to them."""
    ka, kc = jax.random.split(key)
    actor = networks.actor_init(ka, obs_size, action_size, config.hidden_sizes, gaussian=False)
    critics = networks.critics_init(
        kc, obs_size, action_size, config.hidden_sizes, n=n_critics, layer_norm=config.critic_layer_norm
    )
    opt = optimizers(config)
    return State(
        actor, actor, critics, critics, opt.actor.init(actor), opt.critic.init(critics),
        jnp.zeros((), jnp.int32),
    )  # fmt: skip


def explore(config: DDPGConfig, state: State, obs: jnp.ndarray, key: jax.Array) -> jnp.ndarray:
    action = networks.policy_action(state.actor, obs, gaussian=False)
    return common.gaussian_noise(key, action, config.exploration_noise)


def critic_loss(critics, state: State, config: DDPGConfig, batch: Batch):
    # Eq. 6, with the discount the paper's notation leaves out: gamma^m of the n-step return,
    # 0 after touchdown (replay.n_step).
    next_action = networks.policy_action(state.actor_target, batch.next_obs, gaussian=False)
    next_q = networks.q_values(state.critics_target, batch.next_obs, next_action)[0]
    target = batch.reward + batch.discount * next_q
    q = networks.q_values(critics, batch.obs, batch.action)[0]
    return jnp.mean((q - jax.lax.stop_gradient(target)) ** 2), q


def actor_loss(actor, critics, obs):
    # Eq. 7: ascend grad_a Q(s, a)|a=mu(s) grad_theta mu(s), i.e. descend -Q(s, mu(s)).
    return -jnp.mean(networks.q_values(critics, obs, networks.policy_action(actor, obs, gaussian=False))[0])


def update(config: DDPGConfig, state: State, batch: Batch, key: jax.Array) -> tuple[State, dict]:
    del key  # DDPG's update is deterministic
    opt = optimizers(config)
    (c_loss, q), grads = jax.value_and_grad(critic_loss, has_aux=True)(state.critics, state, config, batch)
    critics, critic_opt = common.gradient_step(opt.critic, state.critics, state.critic_opt, grads)
    a_loss, grads = jax.value_and_grad(actor_loss)(state.actor, critics, batch.obs)
    actor, actor_opt = common.gradient_step(opt.actor, state.actor, state.actor_opt, grads)
    state = State(
        actor,
        common.soft_update(state.actor_target, actor, config.tau),  # eq. 9
        critics,
        common.soft_update(state.critics_target, critics, config.tau),  # eq. 8
        actor_opt, critic_opt, state.updates + 1,
    )  # fmt: skip
    return state, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}
