"""The agents' networks: small ReLU MLPs as plain pytrees (lists of ``{"w", "b"}`` layers).

Plain arrays, no module framework, so that a checkpoint is a flat dict of named arrays and the
deployed actor (``uavland.policy``) is the same arithmetic in numpy. Layers start as PyTorch's
``nn.Linear`` does (weights and biases uniform in +-1/sqrt(fan_in)), which is what SB3 and
CleanRL train with.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

#: SB3's bounds on the Gaussian actor's log standard deviation (sac/policies.py LOG_STD_MIN/MAX).
LOG_STD_MIN = -20.0
LOG_STD_MAX = 2.0


def mlp_init(key: jax.Array, sizes: tuple[int, ...]) -> list[dict[str, jnp.ndarray]]:
    """Layers ``sizes[0] -> sizes[1] -> ... -> sizes[-1]``."""
    layers = []
    keys = jax.random.split(key, len(sizes) - 1)
    for layer_key, n_in, n_out in zip(keys, sizes[:-1], sizes[1:], strict=True):
        kw, kb = jax.random.split(layer_key)
        bound = 1.0 / jnp.sqrt(n_in)
        layers.append({
            "w": jax.random.uniform(kw, (n_in, n_out), jnp.float32, -bound, bound),
            "b": jax.random.uniform(kb, (n_out,), jnp.float32, -bound, bound),
        })  # fmt: skip
    return layers


def mlp_apply(layers: list[dict[str, jnp.ndarray]], x: jnp.ndarray) -> jnp.ndarray:
    """ReLU between layers, linear output."""
    for layer in layers[:-1]:
        x = jax.nn.relu(x @ layer["w"] + layer["b"])
    return x @ layers[-1]["w"] + layers[-1]["b"]


# ---- actors ---------------------------------------------------------------------------------------
# A deterministic actor (DDPG, TD3) outputs tanh(mlp(s)); a Gaussian actor (SAC) outputs the mean
# and log-std of a Gaussian squashed by tanh, and acts deterministically with tanh(mean). Either
# way the deployed policy is tanh of the first ``action_size`` outputs of the MLP.


def actor_init(key, obs_size: int, action_size: int, hidden: tuple[int, ...], gaussian: bool):
    return mlp_init(key, (obs_size, *hidden, 2 * action_size if gaussian else action_size))


def policy_action(layers, obs: jnp.ndarray, gaussian: bool) -> jnp.ndarray:
    """The deterministic action in [-1, 1]: tanh of the first ``action_size`` outputs."""
    out_size = layers[-1]["b"].shape[-1]
    return jnp.tanh(mlp_apply(layers, obs)[..., : out_size // 2 if gaussian else out_size])


def gaussian_head(layers, obs: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    out = mlp_apply(layers, obs)
    mean, log_std = jnp.split(out, 2, axis=-1)
    return mean, jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)


def gaussian_sample(layers, obs: jnp.ndarray, key: jax.Array) -> tuple[jnp.ndarray, jnp.ndarray]:
    """A squashed Gaussian action and its log-probability (Haarnoja et al. 2018, appendix C)."""
    mean, log_std = gaussian_head(layers, obs)
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    log_prob = jnp.sum(-0.5 * ((u - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi), -1)
    # log(1 - tanh(u)^2) written stably: 2 (log 2 - u - softplus(-2u)).
    log_prob = log_prob - jnp.sum(2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u)), -1)
    return jnp.tanh(u), log_prob


# ---- critics --------------------------------------------------------------------------------------
# ``n`` Q networks are stored stacked (leading axis n) and evaluated with one vmap: DDPG n = 1,
# TD3 and SAC n = 2 (the twin critics).


def critics_init(key, obs_size: int, action_size: int, hidden: tuple[int, ...], n: int):
    return jax.vmap(lambda k: mlp_init(k, (obs_size + action_size, *hidden, 1)))(jax.random.split(key, n))


def q_values(critics, obs: jnp.ndarray, action: jnp.ndarray) -> jnp.ndarray:
    """(n, batch) Q values of every critic."""
    x = jnp.concatenate([obs, action], axis=-1)
    return jax.vmap(lambda layers: mlp_apply(layers, x)[..., 0])(critics)


def value_init(key, obs_size: int, hidden: tuple[int, ...]):
    return mlp_init(key, (obs_size, *hidden, 1))


def value(layers, obs: jnp.ndarray) -> jnp.ndarray:
    return mlp_apply(layers, obs)[..., 0]
