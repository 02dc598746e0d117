"""SAC with a learned temperature (Haarnoja et al. 2018b, "Soft Actor-Critic Algorithms and
Applications"; SB3's ``SAC``): twin Q with soft-updated targets, no V network, alpha tuned so the
policy's entropy stays near ``target_entropy`` (default -dim(A)). The paper names tuning alpha as
the fix for its SAC's unstable convergence. ``learn_alpha=False`` gives a fixed or scheduled alpha.

The soft Bellman target is eq. 12 with V(s') written out as eq. 14 on the target critics.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from uavland.agents import common, networks
from uavland.agents.config import SACConfig
from uavland.agents.replay import Batch
from uavland.struct import pytree_dataclass


@pytree_dataclass
class State:
    actor: list
    critics: list  # Q_1, Q_2 stacked
    critics_target: list
    log_alpha: jnp.ndarray  # ()
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    alpha_opt: optax.OptState
    updates: jnp.ndarray  # () int32


class Optimizers(NamedTuple):
    actor: optax.GradientTransformation
    critic: optax.GradientTransformation  # one for the stacked critics
    alpha: optax.GradientTransformation  # log alpha's (its state is kept when learn_alpha=False)


def optimizers(config: SACConfig) -> Optimizers:
    """Each network's optimiser, built from the config here only (``init`` and ``update`` both
    use these)."""
    return Optimizers(
        actor=common.adam(config.actor_lr), critic=common.adam(config.critic_lr),
        alpha=common.adam(config.alpha_lr),
    )  # fmt: skip


def init(config: SACConfig, key: jax.Array, obs_size: int, action_size: int) -> State:
    ka, kc = jax.random.split(key)
    actor = networks.actor_init(ka, obs_size, action_size, config.hidden_sizes, gaussian=True)
    critics = networks.critics_init(
        kc, obs_size, action_size, config.hidden_sizes, n=2, layer_norm=config.critic_layer_norm
    )
    log_alpha = jnp.log(jnp.asarray(config.alpha, jnp.float32))
    opt = optimizers(config)
    return State(
        actor, critics, critics, log_alpha, opt.actor.init(actor), opt.critic.init(critics),
        opt.alpha.init(log_alpha), jnp.zeros((), jnp.int32),
    )  # fmt: skip


def explore(config: SACConfig, state: State, obs: jnp.ndarray, key: jax.Array) -> jnp.ndarray:
    return networks.gaussian_sample(state.actor, obs, key)[0]


def current_alpha(config: SACConfig, state: State) -> jnp.ndarray:
    if config.learn_alpha:
        return jnp.exp(state.log_alpha)
    return common.scheduled_alpha(config.alpha, config.alpha_end, config.alpha_decay_updates, state.updates)


def critic_loss(critics, state: State, config: SACConfig, alpha, batch: Batch, key: jax.Array):
    next_action, next_log_prob = networks.gaussian_sample(state.actor, batch.next_obs, key)
    # Eq. 14 on the target critics: V(s') = min_i Q_i'(s', a') - alpha log pi(a'|s'), a' ~ pi.
    next_q = jnp.min(networks.q_values(state.critics_target, batch.next_obs, next_action), axis=0)
    next_v = next_q - alpha * next_log_prob
    # Eq. 12: Q(s, a) = r + gamma V(s'), n-step: batch.discount = gamma^m, 0 after touchdown.
    target = jax.lax.stop_gradient(batch.reward + batch.discount * next_v)
    q = networks.q_values(critics, batch.obs, batch.action)
    return jnp.sum(jnp.mean((q - target) ** 2, axis=-1)), q


def actor_loss(actor, critics, alpha, obs, key):
    # Ascend E_a~pi[min_i Q_i(s, a) - alpha log pi(a|s)] (reparameterised).
    action, log_prob = networks.gaussian_sample(actor, obs, key)
    q = jnp.min(networks.q_values(critics, obs, action), axis=0)
    return jnp.mean(alpha * log_prob - q), log_prob


def alpha_loss(log_alpha, log_prob, target_entropy):
    # SB3: -(log alpha * (log pi + target_entropy)).mean(), with log pi held fixed.
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(log_prob + target_entropy))


def update(config: SACConfig, state: State, batch: Batch, key: jax.Array) -> tuple[State, dict]:
    k_critic, k_actor = jax.random.split(key)
    opt = optimizers(config)
    alpha = current_alpha(config, state)
    (c_loss, q), grads = jax.value_and_grad(critic_loss, has_aux=True)(
        state.critics, state, config, alpha, batch, k_critic
    )
    critics, critic_opt = common.gradient_step(opt.critic, state.critics, state.critic_opt, grads)
    (a_loss, log_prob), grads = jax.value_and_grad(actor_loss, has_aux=True)(
        state.actor, critics, alpha, batch.obs, k_actor
    )
    actor, actor_opt = common.gradient_step(opt.actor, state.actor, state.actor_opt, grads)
    log_alpha, alpha_opt = state.log_alpha, state.alpha_opt
    if config.learn_alpha:
        action_size = batch.action.shape[-1]
        target_entropy = -float(action_size) if config.target_entropy is None else config.target_entropy
        grads = jax.grad(alpha_loss)(log_alpha, log_prob, target_entropy)
        log_alpha, alpha_opt = common.gradient_step(opt.alpha, log_alpha, alpha_opt, grads)
    state = State(
        actor, critics, common.soft_update(state.critics_target, critics, config.tau), log_alpha,
        actor_opt, critic_opt, alpha_opt, state.updates + 1,
    )  # fmt: skip
    metrics = {
        "critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q), "alpha": alpha,
        "entropy": -jnp.mean(log_prob),
    }  # fmt: skip
    return state, metrics
