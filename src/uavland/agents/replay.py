"""The replay buffer: a fixed-capacity ring of transitions, a pytree (lives inside ``jax.jit``),
and the n-step returns that fill it.

A stored transition is n-step (Sutton & Barto 2018, section 7.1; Hessel et al. 2018, "Rainbow"):
``reward`` is sum_k gamma^k r_{t+k} over the next m <= n steps of the same episode, ``next_obs``
the observation after them, and ``discount`` is gamma^m, or 0 when the episode terminated inside
the window (touchdown: no bootstrap). So every critic's target is ``reward + discount * V(next_obs)``.
A truncation is not a termination: a time limit is not a state of the world, so the target
bootstraps through it from the real last observation (Pardo et al. 2018, "Time Limits in
Reinforcement Learning"; SB3's ``handle_timeout_termination``); the window just ends there.
With n = 1 this is the usual one-step transition.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from uavland.struct import pytree_dataclass


@pytree_dataclass
class Batch:
    obs: jnp.ndarray  # (n, obs_size)
    action: jnp.ndarray  # (n, action_size), normalised to [-1, 1]
    reward: jnp.ndarray  # (n,)
    next_obs: jnp.ndarray  # (n, obs_size) the observation the target bootstraps from
    discount: jnp.ndarray  # (n,) float32 gamma^m, 0 if the episode terminated within the window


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


def n_step(
    obs: jnp.ndarray,
    action: jnp.ndarray,
    reward: jnp.ndarray,
    next_obs: jnp.ndarray,
    terminated: jnp.ndarray,
    valid: jnp.ndarray,
    gamma: float,
    n: int,
) -> Batch:
    """The n-step transitions of one episode, given as its T one-step transitions, all at once
    (``push`` makes the same ones step by step, each as soon as it is complete).

    Rows ``t`` with ``valid[t]`` are the episode's steps (a prefix: the episode ends at its last
    valid step, by termination or truncation); the rest are ignored. Row t of the result starts
    at step t and runs m = min(n, steps left) steps: the return, the observation after the last
    of them, and gamma^m (0 if that last step terminated). Rows beyond the episode are garbage,
    to be dropped with ``valid`` by ``add``."""
    steps = reward.shape[0]
    valid = jnp.asarray(valid, bool)

    def shifted(x, k, fill):
        pad = jnp.full((k, *x.shape[1:]), fill, x.dtype)
        return jnp.concatenate([x[k:], pad])[:steps]

    total = jnp.zeros_like(reward)
    length = jnp.zeros(steps, jnp.int32)
    for k in range(n):
        inside = shifted(valid, k, False)
        total = total + jnp.where(inside, gamma**k * shifted(reward, k, 0.0), 0.0)
        length = length + inside.astype(jnp.int32)
    last = jnp.clip(jnp.arange(steps) + length - 1, 0, steps - 1)
    discount = jnp.where(terminated[last] > 0, 0.0, gamma ** length.astype(jnp.float32))
    return Batch(obs, action, total, next_obs[last], discount.astype(jnp.float32))


@pytree_dataclass
class Window:
    """Each vehicle's last transitions whose n-step window is still open, oldest first: the
    leading axes are (vehicles, n). ``reward`` is the discounted sum of the window so far,
    ``steps`` its length m, ``open`` which slots hold a transition."""

    obs: jnp.ndarray  # (vehicles, n, obs_size)
    action: jnp.ndarray  # (vehicles, n, action_size)
    reward: jnp.ndarray  # (vehicles, n)
    steps: jnp.ndarray  # (vehicles, n) int32
    open: jnp.ndarray  # (vehicles, n) bool


def window(vehicles: int, n: int, obs_size: int, action_size: int) -> Window:
    """An empty window of ``n``-step returns for ``vehicles`` vehicles."""
    z = lambda *shape: jnp.zeros((vehicles, n, *shape), jnp.float32)  # noqa: E731
    return Window(z(obs_size), z(action_size), z(), jnp.zeros((vehicles, n), jnp.int32),
                  jnp.zeros((vehicles, n), bool))  # fmt: skip


def push(
    win: Window,
    obs: jnp.ndarray,
    action: jnp.ndarray,
    reward: jnp.ndarray,
    next_obs: jnp.ndarray,
    terminated: jnp.ndarray,
    truncated: jnp.ndarray,
    active: jnp.ndarray,
    gamma: float,
) -> tuple[Window, Batch, jnp.ndarray]:
    """One step of every vehicle (rows of the arguments; ``active`` false for a vehicle that is
    not flying, whose step is ignored) into the window. Returns the window and the n-step
    transitions this step completed, as ``vehicles * n`` rows and their validity, for ``add``.

    A transition is complete when its window holds n steps, or when the episode ends inside it
    (termination: discount 0; truncation: gamma^m, bootstrapping from the real last
    observation). So each step of an episode enters the buffer n - 1 steps after it was flown,
    or at the episode's end if that comes first: the updates of the next step already sample it
    (SB3's ``NStepReplayBuffer`` computes the same returns at sampling time)."""
    vehicles, n = win.open.shape
    active = jnp.asarray(active, bool)
    reward = jnp.where(active, reward, 0.0)
    # every open window takes this step's reward, discounted by its length so far
    grown = jnp.where(win.open, win.reward + gamma ** win.steps.astype(jnp.float32) * reward[:, None], 0.0)
    shift = lambda old, new: jnp.concatenate([old[:, 1:], new[:, None].astype(old.dtype)], axis=1)  # noqa: E731
    win = Window(
        shift(win.obs, obs), shift(win.action, action), shift(grown, reward),
        shift(win.steps + win.open, jnp.ones(vehicles, jnp.int32)), shift(win.open, active),
    )  # fmt: skip
    ended = jnp.asarray(terminated, bool) | jnp.asarray(truncated, bool)
    complete = win.open & ((win.steps >= n) | ended[:, None])
    discount = jnp.where(jnp.asarray(terminated, bool)[:, None], 0.0, gamma ** win.steps.astype(jnp.float32))
    rows = Batch(
        win.obs.reshape(vehicles * n, -1), win.action.reshape(vehicles * n, -1), win.reward.reshape(-1),
        jnp.repeat(next_obs, n, axis=0), discount.reshape(-1),
    )  # fmt: skip
    return dataclasses.replace(win, open=win.open & ~complete), rows, complete.reshape(-1)
