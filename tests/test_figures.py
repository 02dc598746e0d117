"""The figures say what they show: a trailing average, every flight whole with its start and its
end visible, evaluation success beside reward, the references (pd, zero) as reference lines, the
reward against environment steps on request (`uavland plot --x steps`)."""


import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from uavland import plotting
from uavland.agents import plots
from uavland.experiments import figures
from uavland.experiments.runs import RunResult
from uavland.plotting import plt
from uavland.task.landing import LandingParams


def test_trailing_average_uses_no_later_episode():
    np.testing.assert_allclose(plots.trailing_average([1, 2, 3, 4], window=2), [1, 1.5, 2.5, 3.5])
    values = np.random.default_rng(0).normal(size=50)
    changed = values.copy()
    changed[30:] += 1000.0  # the future changes: nothing before it may move
    np.testing.assert_array_equal(plots.trailing_average(values)[:30], plots.trailing_average(changed)[:30])
    np.testing.assert_allclose(plots.trailing_average(values)[19], values[:20].mean())
    with pytest.raises(ValueError, match="window must be >= 1, got 0"):
        plots.trailing_average(values, window=0)


def _line(start, end, steps=30):
    t = np.linspace(0.0, 1.0, steps)[:, None]
    position = (1 - t) * np.asarray(start) + t * np.asarray(end)
    return np.hstack([position, np.zeros_like(position)])


def _pixels_of(fig, rgb: str) -> int:
    from matplotlib.colors import to_rgb

    image = plotting.figure_rgb(fig).astype(int)
    return int((np.abs(image - np.array(to_rgb(rgb)) * 255).sum(axis=-1) <= 3).sum())


def test_flight_figure_holds_every_flight_and_marks_starts_and_ends():
    task = LandingParams()
    flights = [_line([2.5, -2.8, 2.0], [0.1, 0.1, 0.0]),  # onto the red square
               _line([-2.9, 2.9, 2.0], [-5.2, 4.1, 0.0]),  # down beside the platform, beyond 3 m
               _line([1.0, 1.0, 2.0], [1.5, 1.2, 0.0])]  # fmt: skip
    outcomes = plotting.touchdown_outcomes([1, 1, 1], [1, 0, 1], [1, 0, 0])
    assert outcomes == ["red square", "beside the platform", "platform"]
    fig = plotting.flight_figure(flights, task, outcomes=outcomes)
    ax = fig.axes[0]
    assert ax.get_xlim()[0] < -5.2 and ax.get_ylim()[1] > 4.1  # nothing clipped at +-3 m
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[:2] == ["flight", "start"]
    assert {"end: red square", "end: platform", "end: beside the platform"} <= set(legend)
    assert any(t.startswith("platform (4 m x 4 m)") for t in legend)
    plt.close(fig)


def test_touchdown_markers_are_drawn_over_the_platform():
    """A touchdown marker on the platform shows as many pixels of its own colour as one beside it:
    the translucent platform is not drawn over it (before, small black dots sank under it)."""
    task = LandingParams()
    marker_colour = plotting.OUTCOME_STYLE["platform"][1]
    counts = []
    for end in ([0.1, 0.1, 0.0], [-3.5, 3.5, 0.0]):  # on the platform (over the red square), beside it
        fig = plotting.flight_figure([_line([1.0, 1.0, 2.0], end)], task, outcomes=["platform"])
        counts.append(_pixels_of(fig, marker_colour))
    assert counts[1] >= 20 and counts[0] >= 0.9 * counts[1], counts


def test_reward_figure_shows_evaluation_success_beside_reward():
    episodes = [{"episode": i + 1, "episode_return": float(i)} for i in range(40)]
    evaluations = [{"episode": e, "success_rate": s, "red_zone_rate": r}
                   for e, s, r in ((10, 0.5, 0.1), (20, 0.9, 0.5), (40, 1.0, 0.9))]  # fmt: skip
    fig = plots.reward_figure(episodes, "sac", evaluations)
    reward_ax, eval_ax = fig.axes
    labels = [line.get_label() for line in reward_ax.get_lines()]
    assert "trailing average (last 20 episodes)" in labels
    np.testing.assert_allclose(reward_ax.get_lines()[1].get_ydata(), plots.trailing_average(np.arange(40.0)))
    success = next(line for line in eval_ax.get_lines() if line.get_label() == "on the platform")
    assert list(success.get_xdata()) == [10, 20, 40] and list(success.get_ydata()) == [0.5, 0.9, 1.0]
    assert reward_ax.get_shared_x_axes().joined(reward_ax, eval_ax)
    plt.close(fig)
    assert len(plots.reward_figure(episodes, "sac").axes) == 1  # a run without evaluations


def _runs(algo, returns, success, seeds=2):
    evals = [{"episode": 10 * (i + 1), "success_rate": s, "red_zone_rate": s / 2}
             for i, s in enumerate(success)]  # fmt: skip
    return [RunResult(algo, seed, list(np.add(returns, seed)), evals, 1.0) for seed in range(seeds)]


def test_compare_figures_draw_references_as_lines_not_learners(tmp_path, monkeypatch):
    drawn = {}

    def keep(fig, out, name):
        drawn[name] = fig
        return []

    monkeypatch.setattr(figures, "_save", keep)
    learner = _runs("sac", np.linspace(0, 400, 40), [0.5, 0.8, 0.9, 1.0])
    pd = _runs("pd", np.full(40, 480.0), [1.0] * 4)
    zero = _runs("zero", np.full(40, 120.0), [0.5] * 4)
    figures.write_all(learner + pd + zero, tmp_path)
    # no reward figure of its own for a reference
    assert set(drawn) == {"reward_sac", "reward_all", "eval_success", "performance_profiles"}
    for name in ("reward_sac", "reward_all"):
        ax = drawn[name].axes[0]
        lines = {line.get_label(): line for line in ax.get_lines()}
        pd_line = next(line for label, line in lines.items() if label.startswith("pd (reference)"))
        assert pd_line.get_linestyle() == "--" and len(set(pd_line.get_ydata())) == 1
        assert pd_line.get_ydata()[0] == pytest.approx(480.5)  # the mean over its seeds and episodes
        assert any(label.startswith("zero (reference)") for label in lines)
        assert sum(isinstance(c, PolyCollection) for c in ax.collections) == 1  # the learner's band only
    success_ax = drawn["eval_success"].axes[0]
    labels = [line.get_label() for line in success_ax.get_lines()]
    assert "sac" in labels and "pd (reference): 1.00" in labels and "zero (reference): 0.50" in labels
    assert sum(isinstance(c, PolyCollection) for c in success_ax.collections) == 1
    for fig in drawn.values():
        plt.close(fig)


def test_plot_draws_a_real_run_against_environment_steps(tmp_path, monkeypatch):
    """`uavland plot RUN --x steps`: the reward curves stand at the cumulative episode lengths
    episodes.jsonl logged, and each evaluation at the steps of the episode count it came after."""
    from uavland.agents import config, run
    from uavland.agents.run_log import EPISODES, EVALUATIONS, read_jsonl
    from uavland.cli.main import main

    # SAC's defaults, as the CI learning run of test_agents_run.py: the same compiled block
    # (fast.compile_key), so with the session's compilation cache this run compiles nothing.
    folder = tmp_path / "run"
    run.train(config.default_config("sac", episodes=16), folder, progress=False)
    drawn, reward_figure = [], plots.reward_figure

    def keep(*args, **kwargs):  # the figure plot_run draws (and closes once saved)
        drawn.append(reward_figure(*args, **kwargs))
        return drawn[-1]

    monkeypatch.setattr(plots, "reward_figure", keep)
    assert main(["plot", str(folder), "--x", "steps", "--flights", "1"]) == 0
    assert (folder / "reward.png").stat().st_size > 1000

    episodes, evaluations = read_jsonl(folder / EPISODES), read_jsonl(folder / EVALUATIONS)
    lengths = np.array([r["length"] for r in episodes])
    assert len(lengths) == 16 and lengths.min() >= 1
    steps = np.cumsum(lengths)
    reward_ax, eval_ax = drawn[0].axes
    for line in reward_ax.get_lines():  # the reward per episode and its trailing average
        np.testing.assert_array_equal(line.get_xdata(), steps)
    assert [e["episode"] for e in evaluations] == [8, 16]
    rates = [
        line for line in eval_ax.get_lines() if line.get_label() in ("on the platform", "on the red square")
    ]
    assert len(rates) == 2
    for line in rates:
        np.testing.assert_array_equal(line.get_xdata(), steps[[7, 15]])
    assert eval_ax.get_xlabel() == plots.X_AXES["steps"]
    # Episodes that touchdown ends early: the axis follows their lengths, not episodes x 40.
    made_up = (40, 12, 40, 7, 40, 40, 25, 3) * 2
    varied = [{**r, "length": length} for r, length in zip(episodes, made_up, strict=True)]
    fig = plots.reward_figure(varied, "sac", evaluations, x="steps")
    np.testing.assert_array_equal(fig.axes[0].get_lines()[1].get_xdata(), np.cumsum(made_up))
    assert list(fig.axes[1].get_lines()[0].get_xdata()) == [207, 414]
    plt.close(fig)

    default = plots.reward_figure(episodes, "sac", evaluations)  # the default axis: episodes
    np.testing.assert_array_equal(default.axes[0].get_lines()[0].get_xdata(), np.arange(1, 17))
    with pytest.raises(ValueError, match="x must be one of"):
        plots.reward_figure(episodes, "sac", x="time")
    for fig in (*drawn, default):
        plt.close(fig)
