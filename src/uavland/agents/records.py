"""Training logs as plain records, and "episodes to solve" (docs/spec.md, section 5).

Works on the logs of one run (``fast.BlockLog`` with a leading blocks axis, or a list of
per-block logs); for a vmapped multi-seed run index the seed first (``jax.tree.map(lambda x:
x[i], logs)``).
"""

from __future__ import annotations

import jax
import numpy as np

from uavland import evaluation

#: docs/spec.md, section 5: an evaluation solves the task at >= 95 % success and >= 80 % red zone.
SOLVE_SUCCESS = 0.95
SOLVE_RED_ZONE = 0.80

EPISODE_FIELDS = ("episode_return", "length", "landed", "red_zone", "touchdown_speed", "distance_to_center")


def _stack(logs):
    if isinstance(logs, list | tuple):
        return jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *logs)
    return jax.tree.map(np.asarray, logs)


def episode_records(logs, first_episode: int = 1) -> list[dict]:
    """One dict per training episode, in order (episode numbers from ``first_episode``)."""
    logs = _stack(logs)
    columns = {f: np.asarray(getattr(logs.episodes, f)).reshape(-1) for f in EPISODE_FIELDS}
    records = []
    flown = np.nonzero(columns["length"] > 0)[0]  # a run's short last round leaves vehicles grounded
    for number, i in enumerate(flown):
        row = {"episode": first_episode + number}
        for f in EPISODE_FIELDS:
            v = columns[f][i]
            row[f] = bool(v) if columns[f].dtype == bool else (int(v) if f == "length" else float(v))
        records.append(row)
    return records


def evaluation_records(
    logs, eval_every: int, first_block: int = 0, episodes: int | None = None
) -> list[dict]:
    """One dict per periodic evaluation: ``episode`` (training episodes consumed before it, at most
    the run's ``episodes``, whose last block may be short) and ``uavland.evaluation.summarize``'s
    measures."""
    logs = _stack(logs)
    blocks = np.asarray(logs.evaluation.landed).shape[0]
    last = np.inf if episodes is None else episodes
    return [
        {"episode": int(min((first_block + b + 1) * eval_every, last)),
         **evaluation.summarize(jax.tree.map(lambda x, b=b: x[b], logs.evaluation))}
        for b in range(blocks)
    ]  # fmt: skip


def solved(summary: dict) -> bool:
    return summary["success_rate"] >= SOLVE_SUCCESS and summary["red_zone_rate"] >= SOLVE_RED_ZONE


def episodes_to_solve(evaluations: list[dict]) -> int | None:
    """Training episodes before the first evaluation that solves; None if none did (docs/spec.md,
    section 5)."""
    for row in evaluations:
        if solved(row):
            return int(row["episode"])
    return None
