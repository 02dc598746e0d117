"""Parts every agent shares: target updates, exploration noise, the temperature schedule, a
gradient step. Written once; the algorithm files hold only their losses and updates."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax


def soft_update(target, online, tau: float):
    """theta' <- tau * theta + (1 - tau) * theta' (paper eqs. 8-9)."""
    return jax.tree.map(lambda t, o: tau * o + (1.0 - tau) * t, target, online)


def gaussian_noise(key: jax.Array, action: jnp.ndarray, std: float) -> jnp.ndarray:
    """Exploration for deterministic actors: action + N(0, std^2), clipped to the action range."""
    return jnp.clip(action + std * jax.random.normal(key, action.shape), -1.0, 1.0)


def scheduled_alpha(alpha: float, alpha_end: float | None, decay_updates: int, updates: jnp.ndarray):
    """A fixed temperature, or one annealed linearly from ``alpha`` to ``alpha_end`` over
    ``decay_updates`` updates (the paper's suggested fix for SAC's late instability)."""
    if alpha_end is None or decay_updates <= 0:
        return jnp.asarray(alpha, jnp.float32)
    fraction = jnp.clip(updates / decay_updates, 0.0, 1.0)
    return jnp.asarray(alpha + (alpha_end - alpha) * fraction, jnp.float32)


def adam(learning_rate: float) -> optax.GradientTransformation:
    """Adam as in SB3 and CleanRL (PyTorch defaults: b1 0.9, b2 0.999, eps 1e-8)."""
    return optax.adam(learning_rate)


def gradient_step(
    optimizer: optax.GradientTransformation, params, opt_state: optax.OptState, grads
) -> tuple[object, optax.OptState]:
    """One step of ``optimizer`` (an algorithm's ``optimizers(config)`` entry) on ``params``."""
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state
