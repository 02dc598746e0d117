"""A training run in a folder: the fast path one block at a time, with logs, checkpoints, resume.

Folder layout (``DIR``)::

    config.json        the TrainConfig (written once, read back by --resume)
    checkpoint.npz     carry after the last finished block (agent, optimisers, replay, RNG key)
    policy.npz         the deterministic actor for ``uavland.load_policy`` (numpy only)
    best_policy.npz    the actor at the best periodic evaluation so far (``load_policy(DIR, best=True)``)
    episodes.jsonl     one line per training episode      (uavland.agents.run_log)
    evaluations.jsonl  one line per periodic evaluation
    metrics.jsonl      update metrics per block
    summary.json       episodes to solve, last evaluation, wall-clock
    tb/                TensorBoard events (if tensorboardX is installed)
"""

from __future__ import annotations

import hashlib
import json
import time
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from uavland import evaluation
from uavland import policy as deploy
from uavland.agents import algorithm, checkpoint, fast, networks, records
from uavland.agents.config import ADDED_AGENT_FIELDS, TrainConfig, from_dict, to_dict
from uavland.agents.run_log import RunLogger

CONFIG = "config.json"
CHECKPOINT = "checkpoint.npz"
SUMMARY = "summary.json"
#: The policy's and checkpoint's record of the config they were trained with (``config_digest``).
DIGEST_KEY = "config_sha256"


def config_digest(config: TrainConfig) -> str:
    """SHA-256 of the config as config.json holds it, less ``episodes`` (extending a run changes
    no trained policy's meaning)."""
    values = {k: v for k, v in to_dict(config).items() if k != "episodes"}
    if values.get("realism") == "off":  # the default, added later: runs from before keep their digest
        del values["realism"]
    agent = dict(values["agent"])
    for name, before in ADDED_AGENT_FIELDS.items():  # likewise the agent fields added later
        if agent.get(name) == before:
            del agent[name]
    values["agent"] = agent
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()


def check_config_digest(directory: str | Path, config: TrainConfig, meta: dict, what: str) -> None:
    """Refuse a config.json that differs from the one ``what`` (a policy or checkpoint file, whose
    metadata is ``meta``) was trained with: it would change what is measured without a word."""
    recorded = meta.get(DIGEST_KEY)
    if recorded is not None and recorded != config_digest(config):
        raise ValueError(
            f"{str(Path(directory) / CONFIG)!r} is not the config {what} was trained with (sha256 "
            f"{config_digest(config)[:12]}..., recorded {recorded[:12]}...): was it edited by hand? "
            f"Restore it, or train a new run with the new config"
        )


def start_over_or_refuse(directory: Path, start_over: bool) -> None:
    """A resume without a checkpoint would redo every logged episode: only when asked."""
    from uavland.agents.run_log import EPISODES, read_jsonl

    logged = len(read_jsonl(directory / EPISODES)) if (directory / EPISODES).is_file() else 0
    if logged and not start_over:
        raise checkpoint.CheckpointError(
            f"cannot resume {str(directory)!r}: {CHECKPOINT} is missing, so all {logged} episodes in "
            f"{EPISODES} would be redone from episode 1 and that log rewritten. Restore the "
            f"checkpoint, or pass --start-over to train the run again from scratch"
        )


def to_policy(config: TrainConfig, agent, episodes: int) -> deploy.Policy:
    """The agent's deterministic actor as a numpy ``uavland.policy.Policy``."""
    layers = algorithm(config.algo).deployed_layers(agent.actor)
    task = {name: getattr(config.task, name) for name in config.task.__dataclass_fields__}
    meta = {
        **deploy.describe(task, config.algo, episodes), "activation": "relu", "output": "tanh",
        DIGEST_KEY: config_digest(config),
    }  # fmt: skip
    return deploy.Policy(layers, meta)


@partial(jax.jit, static_argnums=(3,))
def _fly_actor(layers, params, starts, record: bool, keys):
    act = lambda obs: jnp.tanh(networks.mlp_apply(layers, obs))  # noqa: E731
    return evaluation.rollout(act, params, starts, record, keys)


@partial(jax.jit, static_argnums=(0, 3))
def _fly_fixed(policy, params, starts, record: bool, keys):
    return evaluation.rollout(policy, params, starts, record, keys)


def fly(policy, params, starts, record_trajectory: bool = False, keys=None):
    """``uavland.evaluation.rollout`` compiled once per policy kind and shape: a numpy ``Policy``
    (its weights are arguments, so any trained actor of that size reuses the compilation) or a
    hashable JAX policy (the baselines). ``keys``: each episode's condition key (realism's draws,
    ``evaluation.condition_keys``), the same for every policy flown from them."""
    if isinstance(policy, deploy.Policy):
        layers = [{"w": jnp.asarray(w), "b": jnp.asarray(b)} for w, b in policy.layers]
        return _fly_actor(layers, params, starts, record_trajectory, keys)
    return _fly_fixed(policy, params, starts, record_trajectory, keys)


def save_policy(directory: Path, policy: deploy.Policy, filename: str = deploy.FILENAME) -> None:
    checkpoint.atomic_write_bytes(directory / filename, checkpoint.npz_bytes(policy.arrays(), policy.meta))


def evaluation_score(evaluation_row: dict) -> float:
    """How good a periodic evaluation is, for keeping the best policy: success plus red-zone rate
    (docs/spec.md, section 5 asks for both), so red-zone landings count beyond merely landing."""
    return evaluation_row["success_rate"] + evaluation_row["red_zone_rate"]


def read_config(directory: str | Path) -> TrainConfig:
    path = Path(directory) / CONFIG
    if not path.is_file():
        raise FileNotFoundError(
            f"no {CONFIG} in {str(directory)!r}: is it a folder written by `uavland train`?"
        )
    try:
        # (a run saved before an agent field existed gets the field's earlier value: from_dict)
        return from_dict(json.loads(path.read_text()))
    except (ValueError, KeyError, TypeError) as err:  # JSONDecodeError is a ValueError
        raise ValueError(f"{str(path)!r} is not a valid TrainConfig ({type(err).__name__}: {err})") from err


def check_same_run(saved: dict, config: TrainConfig, path: Path) -> None:
    now = to_dict(config)
    differ = sorted(k for k in set(saved) | set(now) if k != "episodes" and saved.get(k) != now.get(k))
    if differ:
        raise checkpoint.CheckpointError(
            f"checkpoint {str(path)!r} was written by a different config: {differ} differ "
            f"(checkpoint: { {k: saved.get(k) for k in differ} }, "
            f"config.json: { {k: now.get(k) for k in differ} })"
        )


def train(
    config: TrainConfig | None,
    directory: str | Path,
    resume: bool = False,
    episodes: int | None = None,
    progress: bool = True,
    stop_after_blocks: int | None = None,
    start_over: bool = False,
) -> dict:
    """Train into ``directory``; with ``resume`` continue the run there (``config`` ignored; a
    larger ``episodes`` extends it; without a checkpoint, refused unless ``start_over``). Returns
    the summary (also written to summary.json)."""
    out = Path(directory)
    start = time.perf_counter()
    if out.is_dir():
        checkpoint.remove_stale_temporaries(out)  # of writes killed mid-way
    if resume:
        config = read_config(out)
        if not (out / CHECKPOINT).exists():
            start_over_or_refuse(out, start_over)
        if episodes is not None:
            config = from_dict({**to_dict(config), "episodes": episodes})
    else:
        if config is None:
            raise ValueError("train() needs a config unless resume=True")
        if (out / CHECKPOINT).exists() or (out / CONFIG).exists():
            raise ValueError(f"{str(out)!r} already holds a run: resume it (--resume) or pick a new --out")
        out.mkdir(parents=True, exist_ok=True)
        checkpoint.atomic_write_bytes(out / CONFIG, json.dumps(to_dict(config), indent=2).encode())

    carry = fast.init_compiled(config, jax.random.PRNGKey(config.seed))
    blocks_done, elapsed_before, best_score = 0, 0.0, -1.0
    if resume and (out / CHECKPOINT).exists():
        carry, meta = checkpoint.load(out / CHECKPOINT, carry)
        check_same_run(meta["config"], config, out / CHECKPOINT)
        check_config_digest(out, config, meta, CHECKPOINT)
        blocks_done, elapsed_before = int(meta["blocks_done"]), float(meta.get("wall_clock_s", 0.0))
        best_score = float(meta.get("best_score", -1.0))
        done = int(meta.get("episodes_done", config.episodes_before(blocks_done)))
        if done != config.episodes_before(blocks_done):
            raise ValueError(
                f"the run in {str(out)!r} ended with a short last block at episode {done}: it cannot be "
                f"extended to episodes={config.episodes} "
                f"(train a new run, e.g. with --episodes {config.episodes})"
            )
    if blocks_done > config.blocks:
        raise ValueError(
            f"the run already has {config.episodes_before(blocks_done)} episodes, "
            f"more than episodes={config.episodes}"
        )

    logger = RunLogger(out, keep_up_to_episode=config.episodes_before(blocks_done))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=config.episodes, initial=config.episodes_before(blocks_done), unit="ep", desc=config.algo
        )
    try:
        for block in range(blocks_done, config.blocks):
            carry, log = fast.block_compiled(config, carry, config.block_episodes(block))
            episodes_rows = records.episode_records(log, first_episode=config.episodes_before(block) + 1)
            done = config.episodes_before(block + 1)
            eval_rows = records.evaluation_records([log], config.eval_every, first_block=block, episodes=done)
            metrics = {
                k: float(np.nanmean(v)) if np.any(np.isfinite(v)) else None for k, v in log.metrics.items()
            }
            logger.log(episodes_rows, eval_rows, [{"episode": done, **metrics}])
            trained = to_policy(config, carry.agent, done)
            save_policy(out, trained)
            if evaluation_score(eval_rows[0]) > best_score:  # strictly better: the earliest best wins
                best_score = evaluation_score(eval_rows[0])
                save_policy(out, trained, deploy.BEST_FILENAME)
            meta = {"algo": config.algo, "config": to_dict(config), DIGEST_KEY: config_digest(config),
                    "blocks_done": block + 1,
                    "episodes_done": done, "best_score": best_score,
                    "wall_clock_s": elapsed_before + time.perf_counter() - start}  # fmt: skip
            checkpoint.save(out / CHECKPOINT, carry, meta)
            if bar is not None:
                e = eval_rows[0]
                bar.set_postfix(
                    ret=f"{np.mean([r['episode_return'] for r in episodes_rows]):.0f}",
                    success=f"{e['success_rate']:.2f}", red=f"{e['red_zone_rate']:.2f}",
                )  # fmt: skip
                bar.update(config.block_episodes(block))
            if stop_after_blocks is not None and block + 1 - blocks_done >= stop_after_blocks:
                break
    finally:
        logger.close()
        if bar is not None:
            bar.close()
    return write_summary(out, config, elapsed_before + time.perf_counter() - start)


def write_summary(directory: Path, config: TrainConfig, wall_clock_s: float) -> dict:
    from uavland.agents.run_log import EVALUATIONS, read_jsonl

    evaluations = read_jsonl(directory / EVALUATIONS)
    summary = {
        "algo": config.algo, "seed": config.seed,
        "episodes": evaluations[-1]["episode"] if evaluations else 0,
        "episodes_to_solve": records.episodes_to_solve(evaluations),
        "last_evaluation": evaluations[-1] if evaluations else None,
        "wall_clock_s": wall_clock_s,
    }  # fmt: skip
    (directory / SUMMARY).write_text(json.dumps(summary, indent=2))
    return summary
