"""Training speed: our agents (fast path) against Stable-Baselines3, same task, same seeds.

Reports, per algorithm, implementation and seed: episodes to solve (docs/spec.md, section 5: training
episodes before the first periodic evaluation, every ``--eval-every`` episodes over 100 default
starts, with >= 95 % success and >= 80 % red zone), wall-clock to solve (from the start of the
run, compilation included, periodic evaluations excluded for SB3), and update steps per second.
Ours compiles through the persistent compilation cache that ``uavland train`` uses
(``uavland.cli.main.compilation_cache_dir``: a second run of the same config loads it instead of
compiling; ``UAVLAND_JAX_CACHE=off`` measures a cold start).
Medians per algorithm and implementation, and the ratio SB3 / ours, close the table.

Every evaluation, ours and SB3's, is ``uavland.evaluation.rollout`` + ``summarize`` from the
same starts: SB3's actor (Linear-ReLU-Linear-ReLU-Linear, tanh) is copied into the same JAX MLP.

SB3 runs with its defaults (MlpPolicy [256, 256], SAC lr 3e-4 and ent_coef auto, TD3 lr 1e-3,
batch 256, learning_starts 100, one update per step) and n-step returns (``--sb3-n-steps``,
default 3: the best SB3 measured here, so the peer to beat) through ``gymnasium.make(uavland.ENV_ID)``;
TD3 gets ``NormalActionNoise(0.1)`` as in SB3's documented example (its default has no
exploration noise at all). Needs the ``sb3`` extra (``pip install -e .[sb3]``).

    python benchmarks/train_speed.py                      # sac and td3, seeds 0 1 2, both implementations
    python benchmarks/train_speed.py --algos sac --seeds 0 --impls ours
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import uavland
from uavland import evaluation
from uavland.agents import config as agent_config
from uavland.agents import fast, networks, records

EVAL_EPISODES = 100


def train_ours(algo: str, seed: int, max_episodes: int, eval_every: int) -> dict:
    """The CLI's path (one compiled block per evaluation), timed from the first call."""
    cfg = agent_config.default_config(algo, episodes=max_episodes, seed=seed, eval_every=eval_every)
    start = time.perf_counter()
    carry = fast.init_compiled(cfg, jax.random.PRNGKey(seed))
    solved_at, solve_wall, landed_at, steady = None, None, None, []
    for block in range(cfg.blocks):
        t0, before = time.perf_counter(), int(carry.agent.updates)
        carry, log = fast.block_compiled(cfg, carry)
        row = records.evaluation_records([log], cfg.eval_every, first_block=block)[0]  # waits for the block
        done = int(carry.agent.updates) - before  # updates are earned per transition: count them
        if block > 0 and done:
            steady.append(done / (time.perf_counter() - t0))
        if landed_at is None and row["success_rate"] >= records.SOLVE_SUCCESS:
            landed_at = row["episode"]
        if records.solved(row):
            solved_at, solve_wall = row["episode"], time.perf_counter() - start
            break
    total = time.perf_counter() - start
    ups = statistics.median(steady) if steady else float("nan")
    return {
        "episodes_to_solve": solved_at,
        "wall_to_solve_s": solve_wall,
        "updates_per_s": ups,
        "episodes_to_land": landed_at,
        "episodes_run": row["episode"],
        "wall_run_s": total,
    }


def _sb3_actor_layers(model, algo: str) -> list[dict]:
    """SB3's deterministic actor as our layer list: tanh(mlp(obs)) is its predict(deterministic)."""
    if algo == "sac":
        linears = [m for m in model.actor.latent_pi if hasattr(m, "weight")] + [model.actor.mu]
    else:
        linears = [m for m in model.actor.mu if hasattr(m, "weight")]
    return [{"w": jnp.asarray(m.weight.detach().numpy().T), "b": jnp.asarray(m.bias.detach().numpy())}
            for m in linears]  # fmt: skip


def train_sb3(algo: str, seed: int, max_episodes: int, eval_every: int, n_steps: int = 3) -> dict:
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    params = fast.env_params(agent_config.default_config(algo))
    starts = fast.evaluation_starts(agent_config.default_config(algo))
    fly = jax.jit(
        lambda layers: evaluation.rollout(lambda o: jnp.tanh(networks.mlp_apply(layers, o)), params, starts)
    )

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.episodes, self.eval_time, self.solved_at, self.solve_wall = 0, 0.0, None, None
            self.landed_at = None

        def _on_step(self) -> bool:
            self.episodes += int(np.sum(self.locals["dones"]))
            if self.episodes and self.episodes % eval_every == 0 and self.locals["dones"].any():
                t0 = time.perf_counter()
                row = evaluation.summarize(fly(_sb3_actor_layers(self.model, algo)))
                self.eval_time += time.perf_counter() - t0
                if self.landed_at is None and row["success_rate"] >= records.SOLVE_SUCCESS:
                    self.landed_at = self.episodes
                if records.solved(row):
                    self.solved_at = self.episodes
                    self.solve_wall = time.perf_counter() - start - self.eval_time
                    return False
            return self.episodes < max_episodes

    torch.set_num_threads(1)  # two cores: torch's threads and XLA's otherwise fight over them
    start = time.perf_counter()
    env = gym.make(uavland.ENV_ID)
    if algo == "sac":
        model = SAC("MlpPolicy", env, seed=seed, device="cpu", n_steps=n_steps)
    else:
        noise = NormalActionNoise(np.zeros(2), 0.1 * np.ones(2))
        model = TD3("MlpPolicy", env, seed=seed, device="cpu", action_noise=noise, n_steps=n_steps)
    callback = Evaluate()
    model.learn(total_timesteps=max_episodes * 40, callback=callback)
    train_time = time.perf_counter() - start - callback.eval_time
    updates = model._n_updates  # gradient steps taken
    return {
        "episodes_to_solve": callback.solved_at,
        "wall_to_solve_s": callback.solve_wall,
        "updates_per_s": updates / train_time,
        "episodes_to_land": callback.landed_at,
        "episodes_run": callback.episodes,
        "wall_run_s": train_time,
    }


def fmt(x, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, spec)


def main() -> None:
    from uavland.cli.main import enable_compilation_cache

    enable_compilation_cache()
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algos", nargs="+", default=["sac", "td3"], choices=["sac", "td3"])
    parser.add_argument("--impls", nargs="+", default=["ours", "sb3"], choices=["ours", "sb3"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--max-episodes", type=int, default=600, help="give up after this many (default 600)")
    parser.add_argument("--sb3-n-steps", type=int, default=3, help="SB3's n_steps (default 3)")
    parser.add_argument("--eval-every", type=int, default=8, help="episodes between evaluations (default 8)")
    args = parser.parse_args()
    trainers = {"ours": train_ours, "sb3": lambda *a: train_sb3(*a, n_steps=args.sb3_n_steps)}
    rows = []
    print(
        f"{'algo':<6}{'impl':<6}{'seed':>5}{'episodes to solve':>19}"
        f"{'wall to solve (s)':>19}{'updates/s':>11}{'to 95% success':>16}"
        f"{'episodes run':>14}{'wall (s)':>10}"
    )
    for algo in args.algos:
        for impl in args.impls:
            for seed in args.seeds:
                r = trainers[impl](algo, seed, args.max_episodes, args.eval_every)
                rows.append({"algo": algo, "impl": impl, "seed": seed, **r})
                print(
                    f"{algo:<6}{impl:<6}{seed:>5}{fmt(r['episodes_to_solve'], 'd'):>19}"
                    f"{fmt(r['wall_to_solve_s'], '.1f'):>19}{fmt(r['updates_per_s'], '.0f'):>11}"
                    f"{fmt(r['episodes_to_land'], 'd'):>16}{r['episodes_run']:>14d}{r['wall_run_s']:>10.1f}",
                    flush=True,
                )
    print("\nmedians (unsolved runs count as not solved; wall and episodes over solved runs)")
    medians = {}
    for algo in args.algos:
        for impl in args.impls:
            group = [r for r in rows if r["algo"] == algo and r["impl"] == impl]
            solved = [r for r in group if r["episodes_to_solve"] is not None]
            m = {
                "solved": f"{len(solved)}/{len(group)}",
                "episodes": statistics.median([r["episodes_to_solve"] for r in solved]) if solved else None,
                "wall": statistics.median([r["wall_to_solve_s"] for r in solved]) if solved else None,
                "ups": statistics.median([r["updates_per_s"] for r in group]),
            }
            medians[algo, impl] = m
            print(
                f"{algo:<6}{impl:<6} solved {m['solved']:>5}  episodes {fmt(m['episodes'], '.0f'):>5}  "
                f"wall {fmt(m['wall'], '.1f'):>7} s  updates/s {fmt(m['ups'], '.0f'):>6}"
            )
    for algo in args.algos:
        per_episode = {
            impl: statistics.median(
                [r["wall_run_s"] / r["episodes_run"] for r in rows if r["algo"] == algo and r["impl"] == impl]
            )
            for impl in args.impls
        }
        if len(per_episode) == 2:
            print(
                f"{algo}: wall-clock per training episode, SB3 / ours = "
                f"{per_episode['sb3'] / per_episode['ours']:.1f}x "
                f"({per_episode['sb3']:.2f} s / {per_episode['ours']:.3f} s, compilation included in ours)"
            )
        ours, sb3 = medians.get((algo, "ours")), medians.get((algo, "sb3"))
        if ours and sb3 and ours["wall"] and sb3["wall"]:
            print(f"{algo}: SB3 / ours wall-clock to solve = {sb3['wall'] / ours['wall']:.1f}x")


if __name__ == "__main__":
    main()
