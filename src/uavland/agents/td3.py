"""TD3 (Fujimoto et al. 2018), as in the paper's section 3.4, eqs. 10-11.

Twin critics with the min target, target policy smoothing with clipped noise, and the actor and
target networks updated once per ``policy_delay`` critic updates. The actor's loss is DDPG's
(eq. 7) on the first critic, as the paper and Fujimoto et al. write it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from uavland.agents import common, ddpg, networks
from uavland.agents.config import TD3Config
from uavland.agents.ddpg import Optimizers, State, actor_loss, explore, optimizers
from uavland.agents.replay import Batch

__all__ = ["Optimizers", "State", "explore", "init", "optimizers", "update"]


def init(config: TD3Config, key: jax.Array, obs_size: int, action_size: int) -> State:
    """DDPG's state with twin critics (eqs. 10-11)."""
    return ddpg.init(config, key, obs_size, action_size, n_critics=2)


def critic_loss(critics, state: State, config: TD3Config, batch: Batch, key: jax.Array):
    # Target policy smoothing: mu'(s') + clip(N(0, target_noise^2), +-target_noise_clip), clipped to A.
    next_action = networks.policy_action(state.actor_target, batch.next_obs, gaussian=False)
    noise = jnp.clip(
        config.target_noise * jax.random.normal(key, next_action.shape), -config.target_noise_clip,
        config.target_noise_clip,
    )  # fmt: skip
    next_action = jnp.clip(next_action + noise, -1.0, 1.0)
    # Eqs. 10-11: both critics regress on r + gamma * min_i Q_i'(s', a~') (n-step: batch.discount).
    next_q = jnp.min(networks.q_values(state.critics_target, batch.next_obs, next_action), axis=0)
    target = jax.lax.stop_gradient(batch.reward + batch.discount * next_q)
    q = networks.q_values(critics, batch.obs, batch.action)
    return jnp.sum(jnp.mean((q - target) ** 2, axis=-1)), q


def update(config: TD3Config, state: State, batch: Batch, key: jax.Array) -> tuple[State, dict]:
    opt = optimizers(config)  # DDPG's: one for the actor, one for the twin critics
    (c_loss, q), grads = jax.value_and_grad(critic_loss, has_aux=True)(
        state.critics, state, config, batch, key
    )
    critics, critic_opt = common.gradient_step(opt.critic, state.critics, state.critic_opt, grads)
    updates = state.updates + 1

    def delayed(_):
        # The delayed actor (eq. 7 on Q_1) and the soft target updates (eqs. 8-9).
        first = jax.tree.map(lambda x: x[:1], critics)
        a_loss, grads = jax.value_and_grad(actor_loss)(state.actor, first, batch.obs)
        actor, actor_opt = common.gradient_step(opt.actor, state.actor, state.actor_opt, grads)
        return (
            actor, common.soft_update(state.actor_target, actor, config.tau),
            common.soft_update(state.critics_target, critics, config.tau), actor_opt, a_loss,
        )  # fmt: skip

    def wait(_):
        return state.actor, state.actor_target, state.critics_target, state.actor_opt, jnp.float32(jnp.nan)

    actor, actor_target, critics_target, actor_opt, a_loss = jax.lax.cond(
        updates % config.policy_delay == 0, delayed, wait, None
    )
    state = State(actor, actor_target, critics, critics_target, actor_opt, critic_opt, updates)
    return state, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}
