"""Agent steps per second of the MuJoCo backend beside the embedded simulator, in one run.

Every agent step is 0.1 s of simulated flight: 25 physics steps of 4 ms, each running PX4's
cascade and the motor model (one compiled JAX call for all vehicles) and, on MuJoCo, one
``mj_step`` of the world. Rows:

- ``embedded control_step`` N: ``jax.jit(jax.vmap(control_step))`` on N vehicles, one call per
  agent step (the whole substep loop compiled).
- ``mujoco fleet`` N: ``MujocoFleet(N).step`` (N vehicles in one MuJoCo world).
- ``gym.make(backend=...)``: one environment through the Gymnasium API on either backend, PD
  actions, reset at episode end.

Each number is the median of ``--repeats`` timed runs of about ``--seconds`` each, after a warm-up
call that compiles; the ratio column is MuJoCo over embedded at the same N. The machine is shared,
so the load average is printed with the table.

    python benchmarks/mujoco_throughput.py [--repeats 5] [--seconds 1.0] [--batches 1 16 64]
"""

from __future__ import annotations

import argparse
import os
import platform

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from timing import median_rate

import uavland
from uavland.backends import embedded
from uavland.backends.mujoco import MujocoFleet
from uavland.baselines import PDLandingController


def starts(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.column_stack([rng.uniform(-3, 3, (n, 2)), np.full(n, 30.0)])  # high: no ground


def setpoints(n: int) -> np.ndarray:
    return np.random.default_rng(1).uniform(-1.0, 1.0, (16, n, 3)).astype(np.float32)


def embedded_runner(n: int):
    params = embedded.SimParams()
    step = jax.jit(jax.vmap(lambda s, v: embedded.control_step(params, s, v)))
    state = jax.vmap(lambda p: embedded.hover_at(params, p))(jnp.asarray(starts(n), jnp.float32))
    commands = jnp.asarray(setpoints(n))

    def run(calls: int) -> None:
        nonlocal state
        for i in range(calls):
            state = step(state, commands[i % len(commands)])
        jax.block_until_ready(state)

    return run


def mujoco_runner(n: int):
    fleet = MujocoFleet(n)
    fleet.reset(starts(n))
    commands = setpoints(n)

    def run(calls: int) -> None:
        for i in range(calls):
            fleet.step(commands[i % len(commands)])

    return run


def gym_runner(backend: str):
    env = gym.make(uavland.ENV_ID, backend=backend)
    policy = PDLandingController()
    obs, _ = env.reset(seed=0)

    def run(calls: int) -> None:
        nonlocal obs
        for _ in range(calls):
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                obs, _ = env.reset()

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64])
    args = parser.parse_args()

    rows = []
    for n in args.batches:
        e = median_rate(embedded_runner(n), n, args.seconds, args.repeats)
        m = median_rate(mujoco_runner(n), n, args.seconds, args.repeats)
        rows.append((f"control step, N={n}", e, m))
    e = median_rate(gym_runner("embedded"), 1, args.seconds, args.repeats)
    m = median_rate(gym_runner("mujoco"), 1, args.seconds, args.repeats)
    rows.append(("gym.make, 1 env", e, m))

    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}; jax {jax.__version__}, "
          f"mujoco {__import__('mujoco').__version__}")  # fmt: skip
    print(f"{'agent steps/s (median)':<26}{'embedded':>12}{'mujoco':>12}{'mujoco/embedded':>18}")
    for name, e, m in rows:
        print(f"{name:<26}{e:>12.0f}{m:>12.0f}{m / e:>18.3f}")


if __name__ == "__main__":
    main()
