"""Figures of a run: reward per episode (the paper's Figs. 5-7) and 3-D evaluation flights.

The reward curve's x axis counts training episodes (the paper's), or with ``x="steps"``
environment steps: the transitions flown by the end of each episode (episodes differ in length,
touchdown ends them early), each evaluation at the steps of the episode count it came after."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from uavland.agents.run_log import EPISODES, EVALUATIONS, read_jsonl

#: Episodes in the window of the reward curve's trailing average.
SMOOTHING_WINDOW = 20


def trailing_average(values: np.ndarray, window: int = SMOOTHING_WINDOW) -> np.ndarray:
    """Mean of each episode and the ``window - 1`` before it (fewer at the start): a point never
    uses a later episode, so the curve at episode k is what was known at episode k."""
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    values = np.asarray(values, float)
    sums = np.cumsum(np.concatenate([[0.0], values]))
    ends = np.arange(1, values.size + 1)
    begins = np.maximum(ends - window, 0)
    return (sums[ends] - sums[begins]) / (ends - begins)


def trailing_label(window: int = SMOOTHING_WINDOW) -> str:
    return f"trailing average (last {window} episodes)"


#: What the reward curve's x axis can count, and its label under each.
X_AXES = {"episodes": "training episode", "steps": "environment steps in training (transitions)"}


def cumulative_steps(episodes: list[dict]) -> np.ndarray:
    """Environment steps (transitions) flown by the end of each logged training episode."""
    if any("length" not in r for r in episodes):
        raise ValueError(f"the {EPISODES} rows have no 'length': cannot draw against environment steps")
    return np.cumsum(np.array([r["length"] for r in episodes], np.int64))


def steps_after(episodes: list[dict], counts) -> np.ndarray:
    """Environment steps flown after each of ``counts`` training episodes (0 after none): where
    an evaluation logged at an episode count stands on the steps axis."""
    steps = cumulative_steps(episodes)
    at = {0: 0, **{int(r["episode"]): int(n) for r, n in zip(episodes, steps, strict=True)}}
    missing = sorted({int(c) for c in counts} - set(at))
    if missing:
        raise ValueError(f"evaluations after episodes {missing[:5]}, which {EPISODES} does not have")
    return np.array([at[int(c)] for c in counts], np.int64)


def draw_evaluations(ax, evaluations: list[dict], x=None) -> None:
    """Success and red-zone rate of each periodic evaluation, with the solve thresholds dotted;
    at ``x`` (default: the evaluations' episode counts)."""
    from uavland.agents.records import SOLVE_RED_ZONE, SOLVE_SUCCESS

    x = [e["episode"] for e in evaluations] if x is None else x
    panels = (("success_rate", "on the platform", SOLVE_SUCCESS, "tab:green"),
              ("red_zone_rate", "on the red square", SOLVE_RED_ZONE, "tab:red"))  # fmt: skip
    for key, name, threshold, color in panels:
        ax.plot(x, [e[key] for e in evaluations], marker="o", ms=3, color=color, label=name)
        ax.axhline(threshold, color=color, lw=0.8, ls=":")
    ax.set(ylim=(-0.02, 1.02), ylabel="share of evaluation\nepisodes")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8, title="evaluation (dotted: solve threshold)", title_fontsize=8)


def reward_figure(
    episodes: list[dict], algo: str, evaluations: list[dict] | None = None, x: str = "episodes"
):
    """Reward per episode and its trailing average; below it, with ``evaluations``, the periodic
    evaluations' success and red-zone rates on the same axis: training episodes, or with
    ``x="steps"`` environment steps (``cumulative_steps``, ``steps_after``)."""
    import matplotlib.pyplot as plt

    if x not in X_AXES:
        raise ValueError(f"x must be one of {list(X_AXES)}, got {x!r}")
    if x == "steps":
        xs = cumulative_steps(episodes)
    else:
        xs = np.array([r["episode"] for r in episodes])
    y = np.array([r["episode_return"] for r in episodes])
    if evaluations:
        fig, (ax, ax_eval) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, height_ratios=(3, 2))
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(xs, y, color="tab:blue", alpha=0.35, lw=0.8, label="reward per episode")
    ax.plot(xs, trailing_average(y), color="tab:blue", lw=2, label=trailing_label())
    ax.set(ylabel="reward (return of the episode)", title=f"Reward per episode of {algo.upper()}")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if evaluations:
        at = steps_after(episodes, [e["episode"] for e in evaluations]) if x == "steps" else None
        draw_evaluations(ax_eval, evaluations, at)
        ax_eval.set_xlabel(X_AXES[x])
    else:
        ax.set_xlabel("episode" if x == "episodes" else X_AXES[x])
    fig.tight_layout()
    return fig


def plot_run(
    directory: str | Path,
    flights: int = 8,
    seed: int = 1,
    best: bool = False,
    env: str | None = None,
    x: str = "episodes",
) -> list[Path]:
    """Write ``reward.{png,svg}`` and ``flights.{png,svg}`` into the run folder; return their paths.

    The reward curve is drawn against training episodes, or with ``x="steps"`` environment steps.

    The flights are the last policy's, or with ``best`` the best-evaluated one's, on the run's
    task or on ``env`` (``uavland.envs.tasks``; relative to the platform, so a moving one stays put)."""
    import jax
    import matplotlib.pyplot as plt

    from uavland import evaluation, plotting, policy
    from uavland.agents import fast, run

    directory = Path(directory)
    config = run.read_config(directory)
    episodes = read_jsonl(directory / EPISODES)
    if not episodes:
        raise FileNotFoundError(f"no {EPISODES} in {str(directory)!r}: train first")
    if flights < 1:
        raise ValueError(f"--flights must be >= 1, got {flights}")
    if x not in X_AXES:
        raise ValueError(f"--x must be one of {list(X_AXES)}, got {x!r}")
    written = []
    evaluations = read_jsonl(directory / EVALUATIONS) if (directory / EVALUATIONS).is_file() else []
    fig = reward_figure(episodes, config.algo, evaluations, x)
    for ext in ("png", "svg"):
        fig.savefig(directory / f"reward.{ext}", dpi=150)
        written.append(directory / f"reward.{ext}")
    plt.close(fig)

    params = fast.env_params(config if env is None else dataclasses.replace(config, env=env))
    starts = evaluation.default_starts(params, jax.random.PRNGKey(seed), flights)
    flown = policy.load_policy(directory, best=best)
    run.check_config_digest(directory, config, flown.meta, policy.BEST_FILENAME if best else policy.FILENAME)
    result, observations = run.fly(flown, params, starts, record_trajectory=True)
    observations, lengths = np.asarray(observations), np.asarray(result.length)
    trajectories = [observations[: lengths[i] + 1, i] for i in range(flights)]
    summary = evaluation.summarize(result)
    title = (
        f"{config.algo.upper()}{' (best)' if best else ''} "
        f"after {flown.meta.get('episodes', '?')} episodes:\n"
        f"{flights} flights, {summary['success_rate']:.0%} on the platform, "
        f"{summary['red_zone_rate']:.0%} on red"
    )
    outcomes = plotting.touchdown_outcomes(result.touchdown, result.landed, result.red_zone)
    fig = plotting.flight_figure(trajectories, config.task, title=title, outcomes=outcomes)
    for ext in ("png", "svg"):
        fig.savefig(directory / f"flights.{ext}", dpi=150)
        written.append(directory / f"flights.{ext}")
    plt.close(fig)
    return written
