"""The general training path: the same agents on any Gymnasium environment, step by step.

For backends that cannot be compiled into a JAX loop (ROS/MAVROS, MuJoCo, a real vehicle, a
user's own env). The algorithm code is the fast path's: ``init``, ``explore`` and the same
``updates.gradient_updates`` (jitted once per config); only the environment loop is Python.

Conventions: the action space must be a ``Box``; the agent acts in [-1, 1] and its actions are
rescaled to ``[low, high]`` (the buffer stores the normalised action). Bootstrapping follows
``terminated`` only: an episode cut by a ``TimeLimit`` (``truncated``) bootstraps from its real
last observation. Each environment step earns ``config.updates_per_transition`` updates, as on
the fast path (``updates.updates_due``); each step enters the replay buffer as an n-step
transition (``replay.push``) when its window closes or when its episode ends, as
``agent.store_each_step`` says (on the fast path: when its round ends).
The fast path's ``num_envs``, ``eval_*`` and ``task`` fields are not used here.

Resumable: everything training needs to go on (agent, replay buffer, RNG key, episodes done) is
one pytree, ``GymState``, handed to ``on_checkpoint`` at episode ends; ``train_gym(...,
start=state)`` continues from it. Every episode resets the env with a seed drawn from that key,
so a resumed run on a deterministic env is bit-identical to one never interrupted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache, partial
from typing import Any

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from uavland.agents import algorithm, replay, updates
from uavland.agents.config import TrainConfig
from uavland.struct import pytree_dataclass


@pytree_dataclass
class GymState:
    """What the general path needs to go on: a checkpoint's content."""

    agent: Any
    buffer: replay.Buffer
    key: jax.Array
    episodes: jnp.ndarray  # () int32, episodes finished


def init_state(config: TrainConfig, obs_size: int, action_size: int) -> GymState:
    k_agent, key = jax.random.split(jax.random.PRNGKey(config.seed))
    agent = algorithm(config.algo).init(config.agent, k_agent, obs_size, action_size)
    buffer = replay.init(config.buffer_size, obs_size, action_size)
    return GymState(agent, buffer, key, jnp.zeros((), jnp.int32))


@dataclass
class GymRun:
    """The trained agent, the state it was reached in, and one record per episode (this call's)."""

    config: TrainConfig
    state: GymState
    episodes: list[dict] = field(default_factory=list)
    action_low: np.ndarray | None = None
    action_high: np.ndarray | None = None

    @property
    def agent(self):
        return self.state.agent

    def policy(self) -> Callable[[np.ndarray], np.ndarray]:
        """The deterministic policy in the environment's action units (numpy in, numpy out)."""
        act = jax.jit(algorithm(self.config.algo).act)
        low, high = self.action_low, self.action_high
        return lambda obs: (
            low + (np.asarray(act(self.agent.actor, jnp.asarray(obs, jnp.float32))) + 1) / 2 * (high - low)
        )


def _spaces(env: gym.Env) -> tuple[int, int, np.ndarray, np.ndarray]:
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(act_space, gym.spaces.Box) or len(act_space.shape) != 1:
        raise ValueError(f"the agents need a 1-D Box action space, got {act_space}")
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(f"the agents need a 1-D Box observation space, got {obs_space}")
    low, high = act_space.low.astype(np.float32), act_space.high.astype(np.float32)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ValueError(f"the action space must be bounded, got low={low}, high={high}")
    return obs_space.shape[0], act_space.shape[0], low, high


def check_progress(state: GymState, config: TrainConfig) -> None:
    """A run cannot go on to fewer episodes than it has done."""
    if int(state.episodes) > config.episodes:
        raise ValueError(
            f"the run already has {int(state.episodes)} episodes, more than episodes={config.episodes}"
        )


def spaces_of(env: gym.Env) -> tuple[int, int]:
    """Observation and action sizes (after checking the spaces), for ``init_state``."""
    return _spaces(env)[:2]


def _push(config: TrainConfig, win, obs, action, reward, next_obs, terminated, truncated):
    """One step of the one vehicle into the n-step window: the window, and the transitions it
    completed with their validity (``replay.push``)."""
    one = lambda x: jnp.asarray(x, jnp.float32)[None]  # noqa: E731
    return replay.push(
        win, one(obs), one(action), one(reward), one(next_obs), one(terminated) > 0, one(truncated) > 0,
        jnp.ones(1, bool), config.agent.gamma,
    )  # fmt: skip


@lru_cache(maxsize=8)
def _compiled(config: TrainConfig):
    """``train_gym``'s jitted explore, store and learn for ``config`` (hashable), made once per
    process: a second ``train_gym`` with the same config (a resume after a lost vehicle, a test's
    second run) neither traces nor compiles them again."""
    algo = algorithm(config.algo)
    explore = jax.jit(lambda agent, obs, key: algo.explore(config.agent, agent, obs[None], key)[0])
    push = jax.jit(partial(_push, config))
    # The buffer is donated: stored in place, not copied on every step (train_gym copies the
    # state it hands out at episode ends).
    store = jax.jit(replay.add, donate_argnums=0)
    learn = jax.jit(partial(updates.gradient_updates, config))
    return explore, push, store, learn


def train_gym(
    env: gym.Env,
    config: TrainConfig,
    on_episode: Callable[[dict], None] | None = None,
    *,
    start: GymState | None = None,
    on_checkpoint: Callable[[GymState], None] | None = None,
    checkpoint_every: int = 1,
) -> GymRun:
    """Train ``config.algo`` on ``env`` until ``config.episodes`` episodes are done (the first
    ``warmup_episodes`` with uniform random actions, no updates), from ``start`` if given.
    Every ``checkpoint_every`` episodes, and after the last, ``on_checkpoint`` gets the state.
    If the env raises (a vehicle that stopped answering), ``on_checkpoint`` first gets the state
    of the last finished episode, if it has not had it, so nothing learnt is lost; then the
    exception goes on unchanged."""
    if checkpoint_every < 1:
        raise ValueError(f"checkpoint_every must be >= 1 episode, got {checkpoint_every}")
    obs_size, action_size, low, high = _spaces(env)
    state = init_state(config, obs_size, action_size) if start is None else start
    check_progress(state, config)
    explore, push, store, learn = _compiled(config)
    run = GymRun(config, state, action_low=low, action_high=high)
    agent, key = state.agent, state.key
    buffer = jax.tree.map(jnp.copy, state.buffer)  # ``store`` donates it: leave ``start``'s alone
    learned_from = 0  # transitions flown by the learning policy in this call
    handed_over = None  # the state on_checkpoint had last

    try:
        for episode in range(int(state.episodes), config.episodes):
            warmup = episode < config.warmup_episodes
            key, k_reset = jax.random.split(key)
            obs, _ = env.reset(seed=int(jax.random.randint(k_reset, (), 0, 2**31 - 1)))
            total, length, done = 0.0, 0, False
            win, completed = replay.window(1, config.agent.n_steps, obs_size, action_size), []
            while not done:
                key, k_act, k_update = jax.random.split(key, 3)
                if warmup:
                    action = np.asarray(jax.random.uniform(k_act, (action_size,), minval=-1.0, maxval=1.0))
                else:
                    action = np.asarray(explore(agent, jnp.asarray(obs, jnp.float32), k_act))
                env_action = low + (action + 1.0) / 2.0 * (high - low)
                next_obs, reward, terminated, truncated, _ = env.step(
                    env_action.astype(env.action_space.dtype)
                )
                if not warmup:
                    count = int(updates.updates_due(config, learned_from, learned_from + 1))
                    learned_from += 1
                    if count:
                        agent, _ = learn(agent, buffer, k_update, count)
                scaled = config.agent.reward_scale * reward
                win, *rows = push(win, obs, action, scaled, next_obs, terminated, truncated)
                if config.agent.store_each_step:
                    buffer = store(buffer, *rows)
                else:  # at the episode's end
                    completed.append(rows)
                obs, total, length = next_obs, total + float(reward), length + 1
                done = terminated or truncated
            record = {
                "episode": episode + 1,
                "episode_return": total,
                "length": length,
                "terminated": bool(terminated),
            }
            for rows in completed:
                buffer = store(buffer, *rows)
            stored = jax.tree.map(jnp.copy, buffer)  # the next step's ``store`` donates ``buffer``
            run.state = GymState(agent, stored, key, jnp.asarray(episode + 1, jnp.int32))
            run.episodes.append(record)
            if on_episode is not None:
                on_episode(record)
            if on_checkpoint is not None and (
                (episode + 1) % checkpoint_every == 0 or episode + 1 == config.episodes
            ):
                on_checkpoint(run.state)
                handed_over = run.state
    except Exception:  # e.g. a ROS vehicle that stopped answering: keep what was learned
        if on_checkpoint is not None and handed_over is not run.state:
            on_checkpoint(run.state)
        raise
    return run
