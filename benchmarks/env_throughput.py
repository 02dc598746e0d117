"""Agent steps per second of the embedded simulator, and of PyFlyt's QuadX-Hover-v4 as the peer.

Rows (each agent step is 0.1 s of simulated flight, 25 physics substeps of 4 ms for uavland):

- ``gym.make("uavland/Landing-v0")``: one environment through the Gymnasium API (its wrappers,
  action check, host transfer and info conversion included), random actions, reset on episode end.
- ``make_vec`` N: ``gymnasium.make_vec("uavland/Landing-v0", num_envs=N)``, numpy in and out.
- ``control_step`` N: ``jax.jit(jax.vmap(partial(control_step, params)))`` on N vehicles, one call
  per agent step (the simulator alone, the batched call the fast training path compiles), with
  the SimParams compiled in as constants; one row passes them as an argument instead.
- ``functional.step`` N: the same with the landing task (observation, reward, termination).
- ``PyFlyt/QuadX-Hover-v4``: the peer, stepped like the single environment (if installed).

Each number is the median of ``--repeats`` timed runs of about ``--seconds`` each, after a warm-up
call that compiles. The machine is shared, so the load average is printed with the table.

    python benchmarks/env_throughput.py [--repeats 5] [--seconds 1.0] [--batches 1 64 1024 4096]
"""

from __future__ import annotations

import argparse
import functools
import os
import platform

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from timing import median_rate

import uavland
from uavland.backends import embedded
from uavland.envs import functional

PEER_ID = "PyFlyt/QuadX-Hover-v4"


def gym_runner(env: gym.Env, seed: int = 0):
    """Steps ``env`` with pre-drawn random actions, resetting at episode ends."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, (4096, *env.action_space.shape)).astype(env.action_space.dtype)

    def run(n: int) -> None:
        for i in range(n):
            _, _, terminated, truncated, _ = env.step(actions[i % len(actions)])
            if terminated or truncated:
                env.reset()

    return run


def vector_runner(num_envs: int, seed: int = 0):
    env = gym.make_vec(uavland.ENV_ID, num_envs=num_envs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (16, num_envs, 2)).astype(np.float32)

    def run(n: int) -> None:
        for i in range(n):
            env.step(actions[i % len(actions)])

    return run


def control_step_runner(num_vehicles: int, seed: int = 0, params_as_argument: bool = False):
    """``params_as_argument``: pass SimParams to the compiled call (as for per-vehicle params)
    instead of compiling them in as constants (``functools.partial``, what the envs do)."""
    params = embedded.SimParams()
    key = jax.random.PRNGKey(seed)
    starts = jax.random.uniform(key, (num_vehicles, 3), minval=-3.0, maxval=3.0) + jnp.array([0.0, 0.0, 3.5])
    state = jax.vmap(lambda p: embedded.hover_at(params, p))(starts)
    setpoints = jax.random.uniform(key, (num_vehicles, 3), minval=-2.0, maxval=2.0)
    if params_as_argument:
        step = functools.partial(jax.jit(jax.vmap(embedded.control_step, in_axes=(None, 0, 0))), params)
    else:
        step = jax.jit(jax.vmap(functools.partial(embedded.control_step, params)))
    holder = [state]

    def run(n: int) -> None:
        s = holder[0]
        for _ in range(n):
            s = step(s, setpoints)
        jax.block_until_ready(s)
        holder[0] = s

    return run


def functional_step_runner(num_vehicles: int, seed: int = 0):
    params = functional.EnvParams()
    keys = jax.random.split(jax.random.PRNGKey(seed), num_vehicles)
    state, _ = jax.vmap(lambda k: functional.reset(params, k))(keys)
    actions = jax.random.uniform(keys[0], (num_vehicles, 2), minval=-1.0, maxval=1.0)
    step = jax.jit(jax.vmap(functools.partial(functional.step, params)))
    holder = [state]

    def run(n: int) -> None:
        s = holder[0]
        for _ in range(n):
            s, *_ = step(s, actions)
        jax.block_until_ready(s)
        holder[0] = s

    return run


def peer_env() -> gym.Env | None:
    try:
        import PyFlyt.gym_envs  # noqa: F401  (registers the PyFlyt/ ids)
    except ImportError:
        return None
    return gym.make(PEER_ID)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=1.0, help="length of one timed run")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--no-peer", action="store_true", help="skip PyFlyt")
    args = parser.parse_args(argv)

    substeps = embedded.SimParams().substeps
    control_dt = embedded.SimParams().control_dt
    # (name, agent steps/s, physics substeps per agent step, simulated s per agent step)
    rows: list[tuple[str, float, int, float]] = []
    measure = dict(seconds=args.seconds, repeats=args.repeats)

    # Each runner is built right before it is timed (not all up front), and the peer is timed
    # right after the single environment, so that the two see the same load.
    big = max(args.batches)
    runs = [(f'gym.make("{uavland.ENV_ID}")', 1, lambda: gym_runner(gym.make(uavland.ENV_ID)))]
    runs += [(f"make_vec num_envs={n}", n, functools.partial(vector_runner, n)) for n in args.batches]
    runs += [(f"vmap control_step N={n}", n, functools.partial(control_step_runner, n)) for n in args.batches]
    runs += [
        (f"vmap functional.step N={n}", n, functools.partial(functional_step_runner, n)) for n in args.batches
    ]
    runs += [(f"vmap control_step N={big}, params as argument", big,
              functools.partial(control_step_runner, big, params_as_argument=True))]  # fmt: skip
    load_before = os.getloadavg()[0]
    peer = None if args.no_peer else peer_env()
    peer_rate = None
    for i, (name, n, make_runner) in enumerate(runs):
        rows.append((name, median_rate(make_runner(), n, **measure), substeps, control_dt))
        if i == 0 and peer is not None:
            peer_rate = median_rate(gym_runner(peer), 1, **measure)
            # PyFlyt: physics at 240 Hz, its agent step is env_step_ratio aviary steps of
            # updates_per_step physics steps each (1/40 s of flight for QuadX-Hover-v4).
            aviary = peer.unwrapped.env
            peer_substeps = peer.unwrapped.env_step_ratio * aviary.updates_per_step
            peer_row = (PEER_ID, peer_rate, peer_substeps, peer_substeps / aviary.physics_hz)
    if peer is not None:
        rows.append(peer_row)

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"1-min load average {load_before:.2f} at start, {os.getloadavg()[0]:.2f} at end; "
          f"jax {jax.__version__} {jax.default_backend()}; "
          f"median of {args.repeats} x ~{args.seconds} s")  # fmt: skip
    header = f"{'what':<44} {'agent steps/s':>14} {'substeps/s':>14} {'sim s/s':>10} {'x peer':>8}"
    print(header)
    print("-" * len(header))
    for name, rate, n_sub, dt in rows:
        ratio = f"{rate / peer_rate:8.1f}" if peer_rate else f"{'-':>8}"
        print(f"{name:<44} {rate:14,.0f} {rate * n_sub:14,.0f} {rate * dt:10,.0f} {ratio}")
    if peer is None:
        print(f"peer {PEER_ID}: not installed (pip install --no-deps PyFlyt; see docs/performance.md)"
              if not args.no_peer else "peer skipped (--no-peer)")  # fmt: skip


if __name__ == "__main__":
    main()
