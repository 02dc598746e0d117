"""SAC as the paper writes it (section 3.4, eqs. 12-14; Haarnoja et al. 2018a): an actor, twin Q
networks, a V network with a soft-updated target V, and a fixed (or scheduled) entropy weight alpha.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from uavland.agents import common, networks
from uavland.agents.config import SACVConfig
from uavland.agents.replay import Batch
from uavland.agents.sac import explore  # the same squashed-Gaussian sample
from uavland.struct import pytree_dataclass

__all__ = ["Optimizers", "State", "explore", "init", "optimizers", "update"]


@pytree_dataclass
class State:
    actor: list
    critics: list  # q_0, q_1 stacked
    value: list  # V
    value_target: list  # V'
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    value_opt: optax.OptState
    updates: jnp.ndarray  # () int32


class Optimizers(NamedTuple):
    actor: optax.GradientTransformation
    critic: optax.GradientTransformation  # one for the stacked critics
    value: optax.GradientTransformation


def optimizers(config: SACVConfig) -> Optimizers:
    """Each network's optimiser, built from the config here only (``init`` and ``update`` both
    use these)."""
    return Optimizers(
        actor=common.adam(config.actor_lr), critic=common.adam(config.critic_lr),
        value=common.adam(config.value_lr),
    )  # fmt: skip


def init(config: SACVConfig, key: jax.Array, obs_size: int, action_size: int) -> State:
    ka, kc, kv = jax.random.split(key, 3)
    actor = networks.actor_init(ka, obs_size, action_size, config.hidden_sizes, gaussian=True)
    critics = networks.critics_init(
        kc, obs_size, action_size, config.hidden_sizes, n=2, layer_norm=config.critic_layer_norm
    )
    value = networks.value_init(kv, obs_size, config.hidden_sizes)
    opt = optimizers(config)
    return State(
        actor, critics, value, value, opt.actor.init(actor), opt.critic.init(critics),
        opt.value.init(value), jnp.zeros((), jnp.int32),
    )  # fmt: skip


def critic_loss(critics, state: State, config: SACVConfig, batch: Batch):
    # Eq. 12: Q(s_t, a_t) = r_t+1 + gamma V'(s_t+1), on the target V (n-step: batch.discount
    # = gamma^m, 0 after touchdown).
    next_v = networks.value(state.value_target, batch.next_obs)
    target = jax.lax.stop_gradient(batch.reward + batch.discount * next_v)
    q = networks.q_values(critics, batch.obs, batch.action)
    return jnp.sum(jnp.mean((q - target) ** 2, axis=-1)), q


def value_loss(value, critics, alpha, obs, action, log_prob):
    # Eq. 14: V(s_t) = E_a'~pi[min_i q_i(s_t, a') - alpha ln pi(a'|s_t)].
    target = jnp.min(networks.q_values(critics, obs, action), axis=0) - alpha * log_prob
    return jnp.mean((networks.value(value, obs) - jax.lax.stop_gradient(target)) ** 2)


def actor_loss(actor, critics, alpha, obs, key):
    # The paper's actor gradient: ascend E_a'~pi[q_0(s_t, a') - alpha ln pi(a'|s_t)] (q_0, not the min).
    action, log_prob = networks.gaussian_sample(actor, obs, key)
    q0 = networks.q_values(critics, obs, action)[0]
    return jnp.mean(alpha * log_prob - q0), (action, log_prob)


def update(config: SACVConfig, state: State, batch: Batch, key: jax.Array) -> tuple[State, dict]:
    opt = optimizers(config)
    alpha = common.scheduled_alpha(config.alpha, config.alpha_end, config.alpha_decay_updates, state.updates)
    (c_loss, q), grads = jax.value_and_grad(critic_loss, has_aux=True)(state.critics, state, config, batch)
    critics, critic_opt = common.gradient_step(opt.critic, state.critics, state.critic_opt, grads)
    (a_loss, (action, log_prob)), grads = jax.value_and_grad(actor_loss, has_aux=True)(
        state.actor, state.critics, alpha, batch.obs, key
    )
    actor, actor_opt = common.gradient_step(opt.actor, state.actor, state.actor_opt, grads)
    v_loss, grads = jax.value_and_grad(value_loss)(
        state.value, state.critics, alpha, batch.obs, action, log_prob
    )
    value, value_opt = common.gradient_step(opt.value, state.value, state.value_opt, grads)
    state = State(
        actor, critics, value, common.soft_update(state.value_target, value, config.tau),  # theta_V' update
        actor_opt, critic_opt, value_opt, state.updates + 1,
    )  # fmt: skip
    metrics = {
        "critic_loss": c_loss, "actor_loss": a_loss, "value_loss": v_loss, "q_mean": jnp.mean(q),
        "alpha": alpha, "entropy": -jnp.mean(log_prob),
    }  # fmt: skip
    return state, metrics
