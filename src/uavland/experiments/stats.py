"""The statistics of the comparison: episodes to solve (docs/spec.md, section 5), stability after
convergence, and confidence intervals over seeds.

Intervals follow rliable (Agarwal et al., "Deep RL at the Edge of the Statistical Precipice",
NeurIPS 2021): a percentile bootstrap that resamples whole runs (seeds) with replacement, because
seeds, not episodes, are the independent samples. rliable's aggregate measures are here too: the
interquartile mean (IQM) with a stratified bootstrap interval (runs resampled within each task;
with one task, over seeds) and performance profiles (the share of runs scoring above each
threshold). They are written here, a few lines each, rather than taken from the rliable package
(1.2.0 requires arch, seaborn and absl-py, which this project does not otherwise need).

Episodes to solve is a time to an event that some runs never reach within the budget: those runs
are censored (solved, if ever, after more than the budget), not left out. Since every censored
run is censored at the same time (the budget), the Kaplan-Meier median is the plain median with
the unsolved runs counted as later than any solved one (``censored_median``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uavland.agents import records as agent_records

#: docs/spec.md, section 5: "solved" at the first periodic evaluation with >= 95% success AND >= 80% red
#: zone (the thresholds are the agents' own, defined once there) ...
SOLVE_SUCCESS_RATE = agent_records.SOLVE_SUCCESS
SOLVE_RED_ZONE_RATE = agent_records.SOLVE_RED_ZONE
#: ... measured over at least this many evaluation episodes.
MIN_EVAL_EPISODES = 100

#: rliable's defaults: 95% interval; we resample 10,000 times (rliable's examples use 2,000-50,000).
CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 10_000


def episodes_to_solve(
    eval_episode: Sequence[int],
    success_rate: Sequence[float],
    red_zone_rate: Sequence[float],
    eval_episodes: int,
) -> int | None:
    """Training episodes consumed before the first evaluation that solves the task, or None.

    ``eval_episode[i]`` is the number of training episodes done when evaluation ``i`` ran (a fixed
    schedule), ``success_rate[i]`` and ``red_zone_rate[i]`` its measures over ``eval_episodes``
    deterministic episodes."""
    if eval_episodes < MIN_EVAL_EPISODES:
        raise ValueError(
            f"episodes to solve needs >= {MIN_EVAL_EPISODES} episodes per evaluation "
            f"(docs/spec.md, section 5), "
            f"got {eval_episodes}"
        )
    if not len(eval_episode) == len(success_rate) == len(red_zone_rate):
        raise ValueError(
            f"evaluation curve lengths differ: {len(eval_episode)} episodes, {len(success_rate)} success "
            f"rates, {len(red_zone_rate)} red-zone rates"
        )
    if any(b < a for a, b in zip(eval_episode[:-1], eval_episode[1:], strict=True)):
        raise ValueError(f"evaluation episodes must be non-decreasing, got {list(eval_episode)}")
    for episode, success, red in zip(eval_episode, success_rate, red_zone_rate, strict=True):
        if success >= SOLVE_SUCCESS_RATE and red >= SOLVE_RED_ZONE_RATE:
            return int(episode)
    return None


def stability(eval_return: Sequence[float]) -> float:
    """Spread of the evaluation mean return over the last quarter of the evaluations: their sample
    standard deviation (lower is steadier). Needs at least two evaluations in that quarter, so the
    quarter is rounded up and holds at least two."""
    values = np.asarray(eval_return, dtype=np.float64)
    if values.size < 2:
        raise ValueError(f"stability needs >= 2 evaluations, got {values.size}")
    tail = values[-max(2, math.ceil(values.size / 4)) :]
    return float(np.std(tail, ddof=1))


def bootstrap_ci(
    values: Sequence[float | None],
    confidence: float = CONFIDENCE,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> dict[str, float | int | None]:
    """Mean over seeds and its percentile-bootstrap interval (rliable's method).

    ``None`` and NaN entries (a seed that never solved, a measure that did not exist) are left
    out and counted: the result says over how many seeds (``n``) of how many (``n_total``) it is.
    Deterministic given ``seed``."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if resamples < 1:
        raise ValueError(f"resamples must be >= 1, got {resamples}")
    kept = np.array([v for v in values if v is not None and not math.isnan(v)], dtype=np.float64)
    summary: dict[str, float | int | None] = {"mean": None, "ci_low": None, "ci_high": None}
    summary.update(n=int(kept.size), n_total=len(values))
    if kept.size == 0:
        return summary
    rng = np.random.default_rng(seed)
    means = kept[rng.integers(0, kept.size, size=(resamples, kept.size))].mean(axis=1)
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    summary.update(mean=float(kept.mean()), ci_low=float(low), ci_high=float(high))
    return summary


def mean_band(
    curves: Sequence[Sequence[float]], confidence: float = CONFIDENCE, resamples: int = 2000, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pointwise mean of several seeds' curves (seeds x points) and its bootstrap band, for figures."""
    data = np.asarray(curves, dtype=np.float64)
    if data.ndim != 2 or data.shape[0] < 1:
        raise ValueError(f"curves must be (seeds, points) with >= 1 seed, got shape {data.shape}")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, data.shape[0], size=(resamples, data.shape[0]))
    means = data[picks].mean(axis=1)  # (resamples, points)
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(means, [tail, 100.0 - tail], axis=0)
    return data.mean(axis=0), low, high


#: The IQM's cut: the lowest and the highest quarter of the runs are left out (rliable's IQM).
IQM_TRIM = 0.25


def iqm(scores, axis: int | None = None):
    """Interquartile mean: the mean of the middle 50 % of all runs' scores, ``int(n / 4)`` cut on each
    side as rliable and scipy's ``trim_mean`` cut (so with three runs or fewer nothing is cut).
    Over the last axis of ``(batch, runs)`` scores with ``axis=1``."""
    from scipy.stats import trim_mean

    data = np.asarray(scores, dtype=np.float64)
    if axis is None:
        return float(trim_mean(data.reshape(-1), IQM_TRIM))
    return trim_mean(data, IQM_TRIM, axis=axis)


def stratified_bootstrap_ci(
    scores, statistic=iqm, confidence: float = CONFIDENCE, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0
) -> dict[str, float | int]:
    """``statistic`` of a (runs,) or (runs, tasks) score array and its percentile interval from a
    stratified bootstrap: each task's runs are resampled with replacement separately (rliable's
    ``StratifiedBootstrap``). ``statistic(scores, axis=1)`` must reduce (resamples, runs x tasks)
    to (resamples,), as ``iqm`` and ``np.mean`` do. Deterministic given ``seed``."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    data = np.asarray(scores, dtype=np.float64)
    data = data[:, None] if data.ndim == 1 else data
    if data.ndim != 2 or data.shape[0] < 1 or not np.isfinite(data).all():
        raise ValueError(f"scores must be finite, (runs,) or (runs, tasks), >= 1 run; got shape {data.shape}")
    rng = np.random.default_rng(seed)
    runs, tasks = data.shape
    picks = rng.integers(0, runs, size=(resamples, runs, tasks))  # per task, its own resample of runs
    resampled = np.take_along_axis(data[None], picks, axis=1)
    values = np.asarray(statistic(resampled.reshape(resamples, -1), axis=1))
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(values, [tail, 100.0 - tail])
    return {
        "value": float(statistic(data.reshape(1, -1), axis=1)[0]),
        "ci_low": float(low),
        "ci_high": float(high),
        "n": runs * tasks,
    }


def censored_median(
    episodes: Sequence[int | None],
    budget: int,
    confidence: float = CONFIDENCE,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> dict[str, float | int | None]:
    """Median episodes to solve over all runs, an unsolved run (None) counted as solved after more
    than ``budget`` episodes, with its percentile-bootstrap interval over runs. A median or bound
    that falls on an unsolved run is None: "more than ``budget``" (not reached in the run)."""
    if budget < 1:
        raise ValueError(f"budget must be >= 1 episode, got {budget}")
    if not episodes:
        raise ValueError("censored_median needs >= 1 run")
    solved = [e for e in episodes if e is not None]
    if any(e > budget for e in solved):
        raise ValueError(f"a run solved after {max(solved)} episodes, more than the budget {budget}")
    times = np.array([math.inf if e is None else e for e in episodes], dtype=np.float64)
    rng = np.random.default_rng(seed)
    # "lower" median: with an even count of runs it is a run's own value, never a mean with infinity
    medians = np.quantile(times[rng.integers(0, times.size, size=(resamples, times.size))], 0.5, axis=1,
                          method="lower")  # fmt: skip
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(medians, [tail, 1.0 - tail], method="lower")

    def finite(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    median = finite(np.quantile(times, 0.5, method="lower"))
    return {"median": median, "ci_low": finite(low), "ci_high": finite(high),
            "solved": len(solved), "n": len(episodes), "budget": int(budget)}  # fmt: skip


def performance_profile(scores, thresholds, confidence: float = CONFIDENCE, resamples: int = 2000,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """rliable's performance profile: for each threshold tau, the share of runs (all tasks) whose
    score exceeds tau, with a stratified-bootstrap band: (share, low, high), each (thresholds,)."""
    taus = np.asarray(thresholds, dtype=np.float64)

    def profile(data):
        return (np.asarray(data).reshape(-1)[:, None] > taus[None, :]).mean(axis=0)

    data = np.asarray(scores, dtype=np.float64)
    data = data[:, None] if data.ndim == 1 else data
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, data.shape[0], size=(resamples, *data.shape))
    curves = np.array([profile(r) for r in np.take_along_axis(data[None], picks, axis=1)])
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(curves, [tail, 100.0 - tail], axis=0)
    return profile(data), low, high
