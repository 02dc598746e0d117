"""The replay buffer: a fixed-capacity ring of transitions, a pytree (lives inside ``jax.jit``).

Each transition stores ``terminated`` (touchdown), never ``truncated``: a time limit is not a
state of the world, so the target bootstraps through it (Pardo et al. 2018, "Time Limits in
Reinforcement Learning"; SB3's ``handle_timeout_termination``). ``next_obs`` is always the real
next observation, also at the last step of a truncated episode.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from uavland.struct import pytree_dataclass


@pytree_dataclass
class Batch:
    obs: jnp.ndarray  # (n, obs_size)
    action: jnp.ndarray  # (n, action_size), normalised to [-1, 1]
    reward: jnp.ndarray  # (n,)
    next_obs: jnp.ndarray  # (n, obs_size)
    terminated: jnp.ndarray  # (n,) float32 1.0 at touchdown: no bootstrap


@pytree_dataclass
class Buffer:
    data: Batch  # each field (capacity, ...)
    position: jnp.ndarray  # () int32, where the next transition goes
    size: jnp.ndarray  # () int32, transitions stored (<= capacity)

    @property
    def capacity(self) -> int:
        return self.data.reward.shape[0]


def init(capacity: int, obs_size: int, action_size: int) -> Buffer:
    z = lambda *shape: jnp.zeros((capacity, *shape), jnp.float32)  # noqa: E731
    data = Batch(z(obs_size), z(action_size), z(), z(obs_size), z())
    return Buffer(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def add(buffer: Buffer, transitions: Batch, valid: jnp.ndarray) -> Buffer:
    """Append the rows of ``transitions`` where ``valid`` is true, in order, overwriting the oldest."""
    valid = jnp.asarray(valid, bool)
    count = jnp.sum(valid, dtype=jnp.int32)
    slots = (buffer.position + jnp.cumsum(valid, dtype=jnp.int32) - 1) % buffer.capacity
    slots = jnp.where(valid, slots, buffer.capacity)  # out of range: dropped by the scatter
    data = jax.tree.map(
        lambda store, rows: store.at[slots].set(rows.astype(store.dtype), mode="drop"),
        buffer.data,
        transitions,
    )
    return Buffer(
        data, (buffer.position + count) % buffer.capacity, jnp.minimum(buffer.size + count, buffer.capacity)
    )


def sample(buffer: Buffer, key: jax.Array, batch_size: int) -> Batch:
    """``batch_size`` transitions uniformly, with replacement (SB3 and CleanRL sample the same way)."""
    index = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda store: store[index], buffer.data)
