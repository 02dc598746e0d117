"""One place where the comparison calls the agents: ``train_seeds`` (and ``train_one``).

A run is one (algorithm, seed) trained for a fixed number of episodes with evaluations on a fixed
schedule. ``train_seeds`` trains several seeds of one algorithm in one call (the agents' fast path
vmaps them in one compiled loop) and returns one ``RunResult`` per seed. Everything above this
module (scheduler, statistics, figures, report) sees only ``RunResult``.

Evaluation uses ``uavland.evaluation.rollout``/``summarize`` (docs/spec.md, section 5) on one fixed set of
start positions shared by every algorithm and seed, so every run is judged on the same flights.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import socket
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from uavland import baselines, evaluation
from uavland.agents.names import COMPARISON, VARIANTS
from uavland.envs import functional
from uavland.experiments.schedule import Schedule


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One (algorithm, seed) run. ``options`` are the algorithm's hyperparameter overrides."""

    algo: str
    seed: int
    schedule: Schedule = Schedule()
    options: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class RunResult:
    """What one run produced (raw curves only; the measures are derived in ``results``)."""

    algo: str
    seed: int
    #: Undiscounted return of each training episode, in order.
    episode_returns: list[float]
    #: One ``evaluation.summarize`` dict per evaluation, plus ``episode`` (training episodes done).
    evaluations: list[dict[str, float]]
    #: Seconds of the call that trained this run (shared by the seeds trained in the same call).
    wall_clock_s: float
    #: How many seeds shared that call (the vmapped fast path trains several at once).
    seeds_in_call: int = 1
    #: Where it ran ("host:pid"), to tell workers apart on a cluster.
    worker: str = ""
    #: The full configuration it trained with (the agents' TrainConfig as a dict), to rerun it.
    config: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: CPU seconds of that call (all threads of its process): the work, whatever else ran on the machine.
    cpu_s: float = 0.0
    #: The final policy's ``evaluation.summarize`` under each realism preset asked for
    #: (``uavland compare --realism``; ``realism_tests``); empty when none was.
    realism_tests: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunResult:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def evaluation_starts(params: functional.EnvParams, schedule: Schedule):
    return evaluation.default_starts(params, jax.random.PRNGKey(schedule.eval_seed), schedule.eval_episodes)


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


#: A sweep option (not a TrainConfig key): the realism presets every run's final policy is tested
#: under after training (``uavland compare --realism``; docs/realism.md).
REALISM_TESTS = "realism_tests"
#: Key of those tests' starts and draws: what ``uavland eval --seed 1 --realism P`` flies.
REALISM_TEST_SEED = 1


def realism_tests(fly: Callable, presets, params: functional.EnvParams, episodes: int) -> dict[str, dict]:
    """``fly(params, starts, keys) -> Episodes`` under each preset on ``episodes`` fresh starts,
    every policy on the same starts and draws (``uavland eval --seed 1 --realism P``'s)."""
    from uavland.struct import replace
    from uavland.task import realism

    key = jax.random.PRNGKey(REALISM_TEST_SEED)
    starts = evaluation.default_starts(params, key, episodes)
    keys = evaluation.condition_keys(key, episodes)
    return {p: evaluation.summarize(fly(replace(params, realism=realism.from_options(p)), starts, keys))
            for p in presets}  # fmt: skip


# --- reference policies: fixed controllers flown under the same schedule (no learning) -------------


def _train_reference(policy: Callable, seeds, schedule: Schedule, options: dict) -> list[RunResult]:
    options = dict(options)
    presets = options.pop(REALISM_TESTS, ())
    if options:
        raise KeyError(f"reference policies take no options, got {sorted(options)}")
    params = functional.EnvParams()
    starts = evaluation_starts(params, schedule)
    fly = jax.jit(lambda s: evaluation.rollout(policy, params, s))
    results = []
    for seed in seeds:
        began, cpu = time.perf_counter(), time.process_time()
        # Training episodes flown in batches of the evaluation's size: one compilation, not two.
        chunks = -(-schedule.episodes // schedule.eval_episodes)
        n = chunks * schedule.eval_episodes
        train_starts = evaluation.default_starts(params, jax.random.PRNGKey(seed), n)
        batches = train_starts.reshape(chunks, schedule.eval_episodes, 3)
        returns = np.concatenate([np.asarray(fly(b).episode_return) for b in batches])[: schedule.episodes]
        # A fixed policy scores the same at every evaluation: fly the evaluation once.
        once = {"episode": 0, **evaluation.summarize(fly(starts))}
        evals = [{**once, "episode": e} for e in schedule.eval_points()]
        wall = time.perf_counter() - began
        described = {"policy": getattr(policy, "__name__", repr(policy))}  # a function, or the PD's gains
        cpu = time.process_time() - cpu
        results.append(RunResult("", seed, returns.tolist(), evals, wall, 1, _worker(), described, cpu))
    if presets:  # the same policy for every seed: tested once
        keyed = jax.jit(lambda p, s, k: evaluation.rollout(policy, p, s, keys=k))
        tests = realism_tests(keyed, presets, params, schedule.eval_episodes)
        for r in results:
            r.realism_tests = tests
    return results


def _reference(name: str) -> Callable[..., list[RunResult]]:
    def train(seeds, schedule, options):
        policy = baselines.make(name, functional.EnvParams().task.max_horizontal_speed)
        return _train_reference(policy, seeds, schedule, options)

    return train


# --- the agents (uavland.agents): all seeds of a call in one jax.jit(jax.vmap(train)) ---------------

def agent_config(algo: str, schedule: Schedule, options: dict[str, Any]):
    """The agents' TrainConfig for the learner ``algo`` (an algorithm, or a variant of
    ``uavland.agents.names.VARIANTS``: an algorithm under a preset computed from its config)
    under ``schedule``, with ``options`` (``"agent.key"`` or ``"task.key"`` or training keys, as
    ``uavland train --set``) applied; ``options`` win over the variant's preset."""
    from uavland.agents import config as agents_config
    from uavland.agents import presets

    options = {k: v for k, v in options.items() if k != REALISM_TESTS}  # the sweep's, not training's
    base, preset = VARIANTS.get(algo, (algo, None))
    values = agents_config.to_dict(agents_config.default_config(base))
    values.update(episodes=schedule.episodes, eval_every=schedule.eval_every,
                  eval_episodes=schedule.eval_episodes, eval_seed=schedule.eval_seed)  # fmt: skip
    overrides = [f"{k}={json.dumps(v)}" for k, v in options.items()]
    config = agents_config.from_dict(agents_config.apply_overrides(values, overrides))
    if preset is not None:
        scheduled = [f"{k}={json.dumps(v)}" for k, v in presets.SCHEDULED[preset](config).items()]
        config = agents_config.from_dict(agents_config.apply_overrides(values, scheduled + overrides))
    return config


@functools.lru_cache(maxsize=8)
def _compiled_train(config):
    """All seeds of one config in one compiled call; configs are hashable, so a second call with
    the same config (a retry, a resume in the same process) does not compile again."""
    from uavland.agents import fast

    return jax.jit(jax.vmap(fast.make_train(config)))


def _train_agent(algo: str, seeds, schedule: Schedule, options: dict) -> list[RunResult]:
    from uavland.agents import config as agents_config
    from uavland.agents import records as agent_records

    config = agent_config(algo, schedule, options)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds, dtype=jnp.uint32))
    began, cpu = time.perf_counter(), time.process_time()
    out = jax.block_until_ready(_compiled_train(config)(keys))
    wall, cpu = time.perf_counter() - began, time.process_time() - cpu
    results = []
    for i, seed in enumerate(seeds):
        logs = jax.tree.map(lambda x, i=i: np.asarray(x[i]), out.logs)
        returns = [r["episode_return"] for r in agent_records.episode_records(logs)]
        evals = agent_records.evaluation_records(logs, config.eval_every)
        run_config = {**agents_config.to_dict(config), "seed": seed}
        results.append(RunResult("", seed, returns, evals, wall, len(seeds), _worker(), run_config, cpu))
    if options.get(REALISM_TESTS):  # the final policies, as policy.npz holds them
        from uavland.agents import fast

        keyed = jax.jit(
            lambda agent, p, s, k: evaluation.rollout(fast.policy_fn(config, agent), p, s, keys=k)
        )
        for i, r in enumerate(results):
            agent = jax.tree.map(lambda x, i=i: x[i], out.carry.agent)
            fly = functools.partial(keyed, agent)
            r.realism_tests = realism_tests(
                fly, options[REALISM_TESTS], fast.env_params(config), schedule.eval_episodes
            )
    return results


def _agent(algo: str) -> Callable[..., list[RunResult]]:
    return lambda seeds, schedule, options: _train_agent(algo, seeds, schedule, options)


#: Reference policies: the baselines of the static task (``uavland.baselines.BASELINES``), flown
#: under the same schedule, drawn as flat lines for comparison, not learners.
REFERENCES = baselines.STATIC
#: Algorithm name -> trainer ``(seeds, schedule, options) -> list[RunResult]``. Learning agents first.
ALGORITHMS: dict[str, Callable[..., list[RunResult]]] = {
    **{name: _agent(name) for name in COMPARISON},
    **{name: _reference(name) for name in REFERENCES},
}


def split_variant(entry: str) -> tuple[str, str | None]:
    """A sweep's entry as (name, label): a variant of a sweep over hyperparameters
    (``--grid``), ``"name@label"``, trains as ``name``; a plain name has no label."""
    name, at, label = entry.partition("@")
    return name, (label if at else None)


def variant(name: str, label: str) -> str:
    """The entry of ``name``'s variant ``label`` (``split_variant``'s inverse)."""
    return f"{name}@{label}"


def is_reference(entry: str) -> bool:
    """Whether ``entry`` is a reference policy (by its name or an older alias of it:
    ``uavland.baselines.ALIASES``)."""
    return baselines.canonical(split_variant(entry)[0]) in REFERENCES


def is_learner(entry: str) -> bool:
    """Whether ``entry`` (or a variant ``name@label``) is one of uavland's learning agents, whose
    options are TrainConfig overrides."""
    return split_variant(entry)[0] in COMPARISON


def resolve(algo: str) -> Callable[..., list[RunResult]]:
    """The trainer of ``algo``: a name in ``ALGORITHMS`` (or an older alias of a reference's) or
    ``"package.module:function"`` (a user's own trainer with the same signature, importable on
    every worker). A variant ``"name@label"`` trains as ``name`` (its options tell it apart)."""
    algo = baselines.canonical(split_variant(algo)[0])
    if algo in ALGORITHMS:
        return ALGORITHMS[algo]
    if ":" in algo:
        import importlib

        module, _, name = algo.partition(":")
        try:
            return getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as err:
            raise KeyError(f"cannot load trainer {algo!r}: {err}") from err
    raise KeyError(f"unknown algorithm {algo!r}; valid: {sorted(ALGORITHMS)} or 'package.module:function'")


def train_seeds(
    algo: str, seeds, schedule: Schedule | None = None, options: dict | None = None
) -> list[RunResult]:
    """Train ``algo`` once per seed under ``schedule`` (default ``Schedule()``); one ``RunResult``
    per seed, in order."""
    schedule = schedule or Schedule()
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("train_seeds needs at least one seed")
    results = resolve(algo)(seeds, schedule, dict(options or {}))
    if [r.seed for r in results] != seeds:
        raise RuntimeError(f"trainer {algo!r} returned seeds {[r.seed for r in results]}, asked for {seeds}")
    for r in results:
        r.algo = algo
        if len(r.episode_returns) != schedule.episodes:
            raise RuntimeError(
                f"trainer {algo!r} seed {r.seed}: {len(r.episode_returns)} episode returns, "
                f"expected {schedule.episodes}"
            )
        _check_curve(algo, r, schedule)
    return results


def _check_curve(algo: str, result: RunResult, schedule: Schedule) -> None:
    got = [e.get("episode") for e in result.evaluations]
    if got != schedule.eval_points():
        raise RuntimeError(
            f"trainer {algo!r} seed {result.seed}: evaluated at episodes {got}, "
            f"the schedule says {schedule.eval_points()}"
        )


def train_one(spec: RunSpec) -> RunResult:
    return train_seeds(spec.algo, [spec.seed], spec.schedule, spec.options)[0]
