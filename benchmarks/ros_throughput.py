"""Agent steps per second through ROS (lockstep sim-node), and the latency from a state message to
the next setpoint. Run by hand: ``python benchmarks/ros_throughput.py [--episodes 20] [--realtime]``.

It starts its own rosmaster (127.0.0.1, free port) and ``uavland ros sim-node --clock lockstep``,
then flies the PD baseline through ``LandingEnv(backend="ros")``. Peers measured in the same run:
the embedded simulator behind the same Gymnasium shell (``EmbeddedBackend``, no ROS), and the
paper's real-time Gazebo setup (10 agent steps/s; ``--realtime`` measures ours against the
realtime sim-node). Medians over episodes; target >= 200 steps/s in lockstep.

Latency: "state -> setpoint" is from the arrival of the pose message a step produced to the
publication of the next setpoint (the agent's and the task's compute, in this process);
"setpoint -> state" is from publishing a setpoint to the arrival of the pose it produced
(transport both ways plus one simulated control step in the sim-node). Lockstep only: in real
time poses stream at 50 Hz whatever the agent does.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def fly(env, policy, starts, latencies=None):
    """(steps/s of env.step, steps/s including resets, steps) over the episodes."""
    step_rates, total_rates, steps = [], [], 0
    for start in starts:
        t0 = time.perf_counter()
        obs, _ = env.reset(options={"start": start})
        t1, n = time.perf_counter(), 0
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            done, n = terminated or truncated, n + 1
        t2 = time.perf_counter()
        step_rates.append(n / (t2 - t1))
        total_rates.append(n / (t2 - t0))
        steps += n
    return statistics.median(step_rates), statistics.median(total_rates), steps


def instrument(backend, latencies):
    """Time each lockstep setpoint: since the last pose arrived, and until its own pose arrived."""
    send = backend._send

    def timed_send(kind, vector):
        t = time.monotonic()
        if kind == "velocity":  # agent steps only, not the fly-back
            latencies["state->setpoint"].append(t - backend._pose[2])
        send(kind, vector)
        if kind == "velocity":
            latencies["setpoint->state"].append(time.monotonic() - t)

    backend._send = timed_send


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument(
        "--realtime", action="store_true", help="also fly 2 episodes against a realtime sim-node"
    )
    args = parser.parse_args()

    from ros_fixtures import SimNodeProcess

    from uavland.backends.ros.master import RosMaster

    with RosMaster() as master:
        master.apply()
        os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(master.home, "jax-cache"))
        from uavland.backends.embedded import EmbeddedBackend
        from uavland.backends.ros.backend import ensure_node
        from uavland.baselines import PDLandingController
        from uavland.envs.gym_env import LandingEnv

        ensure_node("uavland_benchmark")
        rng = np.random.default_rng(0)
        starts = [[*rng.uniform(-3, 3, 2), 3.0] for _ in range(args.episodes)]
        pd = PDLandingController()
        rows = []

        embedded = LandingEnv(backend=EmbeddedBackend())
        fly(embedded, pd, starts[:2])  # compile
        rows.append(("embedded (Gymnasium shell, no ROS)", *fly(embedded, pd, starts)[:2], None))

        with SimNodeProcess(master, "/bench/mavros", "lockstep"):
            options = dict(namespace="/bench/mavros", clock="lockstep", reset="fly")  # the docs' fly-back
            env = LandingEnv(backend="ros", backend_options=options)
            fly(env, pd, starts[:2])  # handshake, take-off, compile
            latencies = {"state->setpoint": [], "setpoint->state": []}
            instrument(env.backend, latencies)
            step_rate, total_rate, _ = fly(env, pd, starts)
            rows.append(("ROS lockstep (sim-node)", step_rate, total_rate, latencies))
            env.close()

        if args.realtime:
            with SimNodeProcess(master, "/bench_rt/mavros", "realtime"):
                env = LandingEnv(backend="ros", backend_options=dict(namespace="/bench_rt/mavros"))
                step_rate, total_rate, _ = fly(env, pd, starts[:2])
                rows.append(("ROS realtime (sim-node, wall clock)", step_rate, total_rate, None))
                env.close()

    def ms(values, q):
        return f"{1e3 * float(np.quantile(values, q)):7.2f}" if values else "      -"

    print(f"\n{'backend':38s} {'steps/s':>9s} {'+resets':>9s} {'x paper':>8s}  state->setpoint ms (p50/p95)"
          f"  setpoint->state ms (p50/p95)")  # fmt: skip
    for name, rate, total, lat in rows:
        lat = lat or {}
        s2p, p2s = lat.get("state->setpoint", []), lat.get("setpoint->state", [])
        print(f"{name:38s} {rate:9.1f} {total:9.1f} {rate / 10.0:8.1f}  {ms(s2p, 0.5)} / {ms(s2p, 0.95)}"
              f"            {ms(p2s, 0.5)} / {ms(p2s, 0.95)}")  # fmt: skip
    print(f"{'paper (Gazebo, real time, 10 Hz)':38s} {10.0:9.1f} {'':>9s} {1.0:8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
