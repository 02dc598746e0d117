"""The comparison's machinery: statistics on known inputs, the results files and their schema,
the scheduler (processes, retries, resume) and the CLI. Trainers here are cheap stand-ins
(``fake_trainer``: known curves, no learning) so that the tests check the plumbing, plus one
real run of the PD reference through ``uavland compare``."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from uavland.cli.main import main
from uavland.experiments import figures, report, results, stats, sweep
from uavland.experiments.runs import RunResult, Schedule, train_seeds

SHORT = Schedule(episodes=40, eval_every=10, eval_episodes=100)


def fake_trainer(seeds, schedule, options):
    """Known curves: seed s solves at the evaluation after ``(s + 1) * solve_step`` episodes
    (``options["never"]`` for none); writes a line per call to ``options["log"]`` if given."""
    if "log" in options:
        with open(options["log"], "a") as f:
            f.write(f"{list(seeds)}\n")
    if "fail_once" in options and not os.path.exists(options["fail_once"]):
        Path(options["fail_once"]).write_text("failed once")
        raise RuntimeError("injected failure")
    out = []
    for s in seeds:
        solve_at = None if options.get("never") else (s + 1) * options.get("solve_step", 10)
        evals = []
        for i, e in enumerate(schedule.eval_points()):
            solved = solve_at is not None and e >= solve_at
            evals.append({
                "episode": e, "success_rate": 1.0 if solved else 0.5, "red_zone_rate": 0.9 if solved else 0.1,
                "mean_return": 100.0 * i + s, "touchdown_speed": float("nan"),
            })  # fmt: skip
        returns = [float(s + i) for i in range(schedule.episodes)]
        out.append(RunResult("", s, returns, evals, 1.0 + s, len(seeds), f"pid:{os.getpid()}"))
    return out


FAKE = f"{__name__}:fake_trainer"


# ---- statistics on known inputs --------------------------------------------------------------------


def test_episodes_to_solve_is_the_first_evaluation_meeting_both_thresholds():
    episodes = [10, 20, 30, 40]
    # 20: success but not red zone; 30: both (exactly at the thresholds); 40: both again.
    assert stats.episodes_to_solve(episodes, [0.5, 0.99, 0.95, 1.0], [0.1, 0.5, 0.80, 0.9], 100) == 30
    assert stats.episodes_to_solve(episodes, [0.94, 1.0, 1.0, 1.0], [0.9, 0.79, 0.79, 0.79], 100) is None


def test_episodes_to_solve_rejects_too_few_evaluation_episodes_and_bad_curves():
    with pytest.raises(ValueError, match=">= 100"):
        stats.episodes_to_solve([10], [1.0], [1.0], 50)
    with pytest.raises(ValueError, match="lengths differ"):
        stats.episodes_to_solve([10, 20], [1.0], [1.0], 100)
    with pytest.raises(ValueError, match="non-decreasing"):
        stats.episodes_to_solve([20, 10], [0, 0], [0, 0], 100)


def test_stability_is_the_spread_of_the_last_quarter():
    # 8 evaluations: the last quarter is the last 2, std (ddof 1) of [1, 3] is sqrt(2).
    assert stats.stability([50, -50, 9, 9, 9, 9, 1, 3]) == pytest.approx(math.sqrt(2))
    # 5 evaluations: a quarter rounds up to 2.
    assert stats.stability([100, 0, 0, 2, 4]) == pytest.approx(math.sqrt(2))
    with pytest.raises(ValueError, match=">= 2"):
        stats.stability([1.0])


def test_bootstrap_interval_on_known_inputs():
    # Two seeds 0 and 1: resampled means are 0, 0.5, 1 with chances 1/4, 1/2, 1/4, so the 95%
    # percentile interval is exactly [0, 1].
    ci = stats.bootstrap_ci([0.0, 1.0])
    assert (ci["mean"], ci["ci_low"], ci["ci_high"], ci["n"]) == (0.5, 0.0, 1.0, 2)
    same = stats.bootstrap_ci([3.0, 3.0, 3.0])
    assert (same["ci_low"], same["ci_high"]) == (3.0, 3.0)
    # Many seeds from a normal: the interval is close to mean +- 1.96 sigma / sqrt(n).
    x = np.random.default_rng(1).normal(10.0, 2.0, 400)
    ci = stats.bootstrap_ci(x.tolist())
    half = 1.96 * x.std() / math.sqrt(x.size)
    assert ci["ci_low"] == pytest.approx(x.mean() - half, abs=0.05)
    assert ci["ci_high"] == pytest.approx(x.mean() + half, abs=0.05)
    assert stats.bootstrap_ci(x.tolist()) == ci  # deterministic


def test_bootstrap_leaves_out_missing_values_and_counts_them():
    ci = stats.bootstrap_ci([None, 100.0, float("nan"), 300.0])
    assert (ci["mean"], ci["n"], ci["n_total"]) == (200.0, 2, 4)
    empty = stats.bootstrap_ci([None, None])
    assert empty["mean"] is None and empty["n"] == 0 and empty["n_total"] == 2


def test_mean_band_over_seeds():
    mean, low, high = stats.mean_band([[0, 1], [2, 3]])
    np.testing.assert_allclose(mean, [1, 2])
    assert np.all(low <= mean) and np.all(mean <= high)


# ---- sweep, files and schema -----------------------------------------------------------------------


def _config(algos=(FAKE,), seeds=(0, 1), **options):
    return sweep.SweepConfig(algos=algos, seeds=seeds, schedule=SHORT,
                             options={a: dict(options) for a in algos} if options else {})  # fmt: skip


def test_sweep_writes_results_with_the_schema_and_right_statistics(tmp_path):
    data = sweep.sweep(_config(), tmp_path, workers=1)
    on_disk = results.load(tmp_path / "results.json")
    assert on_disk["summary"] == data["summary"] and on_disk["complete"]
    run = on_disk["runs"][FAKE]["1"]
    assert len(run["episode_returns"]) == SHORT.episodes
    assert [e["episode"] for e in run["evaluations"]] == [10, 20, 30, 40]
    assert run["evaluations"][0]["touchdown_speed"] is None  # NaN is written as null
    # seed 0 solves at 10 episodes, seed 1 at 20: mean 15, interval [10, 20] (see the known-input test).
    assert run["measures"]["episodes_to_solve"] == 20
    s = on_disk["summary"][FAKE]
    assert s["episodes_to_solve"] == {"mean": 15.0, "ci_low": 10.0, "ci_high": 20.0, "n": 2, "n_total": 2}
    assert s["solved_seeds"] == 2 and s["final_success_rate"]["mean"] == 1.0
    assert s["final_red_zone_rate"]["mean"] == 0.9
    assert s["stability"]["mean"] == pytest.approx(np.std([200, 300], ddof=1))
    assert s["wall_clock_s"]["mean"] == 1.5
    assert set(s) >= set(results.MEASURES)


def test_never_solved_is_null(tmp_path):
    data = sweep.sweep(_config(never=True), tmp_path, workers=1)
    assert data["runs"][FAKE]["0"]["measures"]["episodes_to_solve"] is None
    assert data["summary"][FAKE]["solved_seeds"] == 0
    assert data["summary"][FAKE]["episodes_to_solve"]["mean"] is None


def test_failed_call_is_reported_and_retried(tmp_path):
    config = _config(fail_once=str(tmp_path / "marker"))
    data = sweep.sweep(config, tmp_path / "out", workers=1)
    assert data["complete"] and len(data["runs"][FAKE]) == 2
    assert len(data["failures"]) == 1 and "injected failure" in data["failures"][0]["error"]
    assert data["failures"][0]["seeds"] == [0, 1] and data["failures"][0]["attempt"] == 1


def test_a_run_that_keeps_failing_is_reported_and_the_rest_kept(tmp_path):
    config = sweep.SweepConfig(algos=(FAKE, "no.such.module:trainer"), seeds=(0,), schedule=SHORT, retries=1)
    with pytest.raises(RuntimeError, match="no.such.module:trainer/seed0"):
        sweep.sweep(config, tmp_path, workers=1)
    data = results.load(tmp_path / "results.json")
    assert not data["complete"] and list(data["runs"]) == [FAKE]
    assert len(data["failures"]) == 2  # the first attempt and its one retry


def test_resume_skips_finished_runs(tmp_path):
    log = tmp_path / "calls.log"
    config = _config(seeds=(0, 1, 2), log=str(log))
    config = sweep.SweepConfig(**{**config.__dict__, "seeds_per_call": 1})
    sweep.sweep(config, tmp_path / "out", workers=1)
    assert log.read_text().split("\n")[:-1] == ["[0]", "[1]", "[2]"]
    (tmp_path / "out" / "runs" / sweep.safe_name(FAKE) / "seed1.json").unlink()  # as if interrupted
    with pytest.raises(ValueError, match="--resume"):
        sweep.sweep(config, tmp_path / "out", workers=1)
    data = sweep.sweep(sweep.load_config(tmp_path / "out"), tmp_path / "out", workers=1, resume=True)
    assert log.read_text().split("\n")[:-1] == ["[0]", "[1]", "[2]", "[1]"]
    assert data["complete"] and sorted(data["runs"][FAKE]) == ["0", "1", "2"]


def test_plan_groups_seeds_into_calls():
    config = sweep.SweepConfig(algos=("a", "b"), seeds=(0, 1, 2), schedule=SHORT, seeds_per_call=2)
    calls = sweep.plan(config, done={("a", 0)})
    assert sorted((c.algo, c.seeds) for c in calls) == [("a", (1, 2)), ("b", (0, 1)), ("b", (2,))]
    assert [len(c.seeds) for c in calls] == [2, 2, 1]  # longest first
    # All seeds of a learner in one call; 3 learners on 2 workers: the last one split in two.
    config = sweep.SweepConfig(algos=("pd", "a", "b", "c"), seeds=(0, 1, 2, 3, 4), schedule=SHORT)
    calls = [(c.algo, c.seeds) for c in sweep.plan(config, done=set(), workers=2)]
    assert calls == [("a", (0, 1, 2, 3, 4)), ("b", (0, 1, 2, 3, 4)), ("c", (0, 1, 2)), ("c", (3, 4)),
                     ("pd", (0, 1, 2, 3, 4))]  # fmt: skip
    assert len(sweep.plan(config, done=set(), workers=1)) == 4


def test_two_worker_processes_share_the_sweep(tmp_path):
    config = sweep.SweepConfig(algos=(FAKE,), seeds=(0, 1, 2, 3), schedule=SHORT, seeds_per_call=1)
    data = sweep.sweep(config, tmp_path, workers=2)
    workers = {r["worker"] for r in data["runs"][FAKE].values()}
    assert len(workers) == 2 and f"pid:{os.getpid()}" not in workers


def test_trainer_that_breaks_the_contract_is_caught():
    def short(seeds, schedule, options):
        return [RunResult("", s, [0.0], [], 0.0) for s in seeds]

    from uavland.experiments import runs

    runs.ALGORITHMS["short-test"] = short
    try:
        with pytest.raises(RuntimeError, match="1 episode returns, expected 40"):
            train_seeds("short-test", [0], SHORT)
    finally:
        del runs.ALGORITHMS["short-test"]
    with pytest.raises(KeyError, match="unknown algorithm 'dqn'"):
        train_seeds("dqn", [0], SHORT)


def test_figures_and_report_from_results(tmp_path):
    data = sweep.sweep(_config(algos=(FAKE, "pd")), tmp_path, workers=1)
    written = figures.write_all(results.runs_of(data), tmp_path)
    names = {p.name for p in written}
    expected = {f"reward_{sweep.safe_name(FAKE)}.png", "reward_all.svg", "eval_success.png"}
    assert expected <= names  # and none for pd, a reference
    assert "reward_pd.png" not in names
    assert all(p.stat().st_size > 1000 for p in written)
    text = report.write(data, tmp_path, sorted(names)).read_text()
    assert "| pd |" in text and "episodes to solve" in text


# ---- the command -----------------------------------------------------------------------------------


def test_compare_command_end_to_end_with_a_real_reference(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "--algos", "pd", "--episodes", "20", "--eval-every", "10", "--seeds", "2",
            "--workers", "1", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    data = json.loads((out / "results.json").read_text())
    assert data["schema_version"] == results.SCHEMA_VERSION
    schedule = {"episodes": 20, "eval_every": 10, "eval_episodes": 100, "eval_seed": 0}
    assert data["config"]["schedule"] == schedule
    # The PD controller reaches the red square from nearly every default start (docs/spec.md, section 1).
    assert data["summary"]["pd"]["final_red_zone_rate"]["mean"] >= 0.9
    assert data["summary"]["pd"]["episodes_to_solve"]["mean"] == 10
    for name in ("REPORT.md", "reward_all.png", "reward_all.svg", "eval_success.svg"):
        assert (out / name).exists(), name
    assert "2/2 runs done" in capsys.readouterr().err
    assert main(["compare", "--resume", str(out), "--workers", "1"]) == 0  # nothing left: rewrites the report
    (out / "REPORT.md").unlink()
    assert main(["compare", "--report", str(out)]) == 0 and (out / "REPORT.md").exists()


def test_compare_command_rejects_bad_input(tmp_path, capsys):
    assert main(["compare", "--algos", "pd,dqn", "--out", str(tmp_path / "x")]) == 2
    assert "unknown algorithm 'dqn'" in capsys.readouterr().err
    assert main(["compare", "--algos", "pd", "--set", "sac:agent.alpha=1", "--out", str(tmp_path / "y")]) == 2
    assert "not in --algos" in capsys.readouterr().err
    assert main(["compare", "--algos", "pd", "--episodes", "25", "--eval-every", "10",
                 "--out", str(tmp_path / "z")]) == 2  # fmt: skip
    assert "multiple of eval_every" in capsys.readouterr().err
    assert main(["compare", "--resume", str(tmp_path / "nothing")]) == 2


# ---- the agents behind the adapter -----------------------------------------------------------------


def test_annealed_sac_is_the_papers_sac_with_a_falling_alpha():
    from uavland.agents import presets
    from uavland.experiments import runs

    config = runs.agent_config("sac-anneal", Schedule(), {})
    plain = runs.agent_config("sac-v", Schedule(), {})
    assert config.algo == "sac-v" and plain.agent.alpha_end is None
    assert config.agent.alpha == plain.agent.alpha and config.agent.alpha_end == presets.ANNEAL_ALPHA_END
    rounds = config.blocks * config.rounds_per_block - config.warmup_rounds
    updates = rounds * config.num_envs * 40 * config.updates_per_transition
    assert config.agent.alpha_decay_updates == int(presets.ANNEAL_FRACTION * updates)
    assert (config.episodes, config.eval_every, config.eval_episodes) == (1200, 8, 100)
    # one evaluation schedule by default: what `uavland train` and `uavland compare` measure agree
    from uavland.agents.config import TrainConfig

    train = TrainConfig()
    assert (train.eval_every, train.eval_episodes, train.eval_seed) == (
        Schedule().eval_every, Schedule().eval_episodes, Schedule().eval_seed)  # fmt: skip
    mine = runs.agent_config("sac-anneal", Schedule(), {"agent.alpha_end": 0.05, "agent.critic_lr": 1e-4})
    assert (mine.agent.alpha_end, mine.agent.critic_lr) == (0.05, 1e-4)
    assert mine.agent.alpha_decay_updates == config.agent.alpha_decay_updates
    wide = runs.agent_config("sac-anneal", Schedule(), {"agent.hidden_sizes": [256, 256]})  # as JSON gives it
    assert wide.agent.hidden_sizes == (256, 256) and hash(wide)  # a tuple: the config stays a jit key
    with pytest.raises(KeyError, match="unknown agent"):
        runs.agent_config("td3", Schedule(), {"agent.alpha": 0.1})


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac-v", "sac", "sac-anneal"])
def test_a_saved_comparison_trains_again_with_the_config_it_recorded(algo):
    """``uavland compare --resume`` of docs/experiment/results.json (the paper preset's sweep)
    rebuilds each learner's config, the variant sac-anneal's schedule included, exactly as it
    trained then (fields added since take their defaults on both sides)."""
    from uavland.agents import config as agents_config
    from uavland.experiments import runs

    data = results.load(Path(__file__).parents[1] / "docs" / "experiment" / "results.json")
    sweep_config = sweep.SweepConfig.from_dict(data["config"])
    recorded = agents_config.from_dict(data["runs"][algo]["0"]["config"])  # seed 0's
    config = runs.agent_config(algo, sweep_config.schedule, sweep_config.options[algo])
    assert config == recorded
    if algo == "sac-anneal":
        assert (config.agent.alpha_end, config.agent.alpha_decay_updates) == (0.02, 23920)


def test_agent_seeds_train_in_one_call_on_the_schedule():
    schedule = Schedule(episodes=8, eval_every=4, eval_episodes=100)
    small = {"agent.hidden_sizes": [16], "updates_per_transition": 0.25, "agent.batch_size": 32}
    a, b = train_seeds("ddpg", [0, 1], schedule, small)
    assert a.seeds_in_call == 2 and a.wall_clock_s == b.wall_clock_s
    assert len(a.episode_returns) == 8 and [e["episode"] for e in a.evaluations] == [4, 8]
    assert a.episode_returns != b.episode_returns  # the seeds are different runs
    assert set(results.EVAL_KEYS) <= set(a.evaluations[0])
    again, _ = train_seeds("ddpg", [0, 1], schedule, small)  # compiled once, run twice
    assert again.episode_returns == a.episode_returns and again.evaluations == a.evaluations


def test_grid_adds_one_variant_per_value_and_each_trains_with_its_options(tmp_path):
    import argparse

    from uavland.cli.compare_commands import add_parser, build_config

    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers())
    args = parser.parse_args([
        "compare", "--algos", FAKE, "--episodes", "40", "--eval-every", "10", "--seeds", "2",
        "--set", f"{FAKE}:never=false", "--grid", f"{FAKE}:solve_step=10,20",
    ])  # fmt: skip
    config = build_config(args)
    variants = [f"{FAKE}@solve_step=10", f"{FAKE}@solve_step=20"]
    assert config.algos == (FAKE, *variants)
    assert config.options[variants[1]] == {"never": False, "solve_step": 20}
    data = sweep.sweep(config, tmp_path, workers=1)
    # seeds 0 and 1 solve after (s + 1) * solve_step episodes
    assert data["summary"][variants[0]]["episodes_to_solve"]["mean"] == 15.0
    assert data["summary"][variants[1]]["episodes_to_solve"]["mean"] == 30.0


def _summary(solved, seeds, solve=None, stability=(10.0, 8.0, 12.0)):
    ci = lambda m, lo, hi: {"mean": m, "ci_low": lo, "ci_high": hi, "n": seeds, "n_total": seeds}  # noqa: E731
    never = {"mean": None, "ci_low": None, "ci_high": None, "n": 0, "n_total": seeds}
    entry = {m: ci(1.0, 1.0, 1.0) for m in results.MEASURES}
    entry.update(solved_seeds=solved, seeds=seeds, stability=ci(*stability),
                 episodes_to_solve=ci(*solve) if solve else never)  # fmt: skip
    return entry


def _seed_runs(*episodes_to_solve):
    """results.json's runs of one algorithm, as much of them as the report reads."""
    measures = {"final_success_rate": 1.0, "final_red_zone_rate": 1.0, "final_mean_return": 400.0}
    return {str(seed): {"measures": {**measures, "episodes_to_solve": e}, "episode_returns": [0.0] * 1200}
            for seed, e in enumerate(episodes_to_solve)}  # fmt: skip


def test_report_verdicts_follow_the_numbers():
    data = {
        "config": {"algos": ["ddpg", "td3", "sac-v", "sac-anneal"], "seeds": [0, 1], "options": {},
                   "schedule": {"episodes": 1200, "eval_every": 20, "eval_episodes": 100, "eval_seed": 0}},
        "summary": {"ddpg": _summary(0, 2), "td3": _summary(2, 2, (400.0, 300.0, 500.0), (5.0, 4.0, 6.0)),
                    "sac-v": _summary(2, 2, (300.0, 200.0, 400.0), (50.0, 40.0, 60.0)),
                    "sac-anneal": _summary(2, 2, (300.0, 250.0, 350.0), (20.0, 15.0, 25.0))},
        "runs": {"ddpg": _seed_runs(None, None), "td3": _seed_runs(300, 500), "sac-v": _seed_runs(200, 400),
                 "sac-anneal": _seed_runs(250, 350)},
        "wall_clock_s": 60.0, "failures": [],
    }  # fmt: skip
    text = report.render(data, [])
    assert "**Agree.** DDPG solved the task in none of 2 seeds" in text
    assert ("**Differ in timing.** td3 solved the task in 2 of 2 seeds; median episodes to solve over all 2, "
            "an unsolved seed counting as >1200: 300 [300, 500]") in text  # fmt: skip
    assert "sooner than the paper's ~1200" in text
    assert "**Agree.** sac-v solved" in text  # 200-400 holds the paper's ~300
    assert "**Agree.** The paper's SAC (sac-v) is less stable late in training than TD3" in text
    assert "**Agree.** The paper suggests a steadier SAC" in text and "sac-anneal is steadier than" in text
    data["summary"]["ddpg"] = _summary(1, 2, (600.0, 600.0, 600.0))
    data["runs"]["ddpg"] = _seed_runs(600, None)
    data["summary"]["sac-anneal"] = _summary(2, 2, (300.0, 250.0, 350.0), (45.0, 30.0, 70.0))
    text = report.render(data, [])
    assert "**Differ.** DDPG solved the task in 1 of 2 seeds (median over all seeds 600 [600, >1200]" in text
    assert "**Not confirmed.** The paper suggests" in text and "sac-anneal is not distinguishable" in text


def test_progress_estimates_time_left_from_finished_calls():
    import io
    import time

    from uavland.experiments.progress import Progress

    progress = Progress(total=10, done=0, workers=2, stream=io.StringIO())
    assert progress.eta() is None and "left ~?" in progress.line()
    progress.durations = [100.0, 90.0, 110.0]  # median 100 s a call
    now = time.perf_counter()
    progress.running = {"a", "b"}
    progress.started = {"a": now - 40.0, "b": now - 90.0}  # 60 s and 10 s left
    progress.queued = 1
    assert progress.eta() == pytest.approx((60 + 10 + 100) / 2, abs=0.5)
    progress.queued = 0
    assert progress.eta() == pytest.approx(60, abs=0.5)  # the longest running call bounds it


def test_compare_checks_every_setting_before_it_trains(tmp_path, capsys):
    from uavland.cli.main import main

    out = tmp_path / "sweep"
    assert main(["compare", "--algos", "td3", "--episodes", "20", "--eval-every", "20",
                 "--eval-episodes", "20", "--seeds", "1", "--out", str(out)]) == 2  # fmt: skip
    assert "--eval-episodes must be >= 100" in capsys.readouterr().err
    assert main(["compare", "--algos", "td3,pd", "--set", "td3:agent.tau=2", "--out", str(out)]) == 2
    assert "agent.tau must be float in (0.0, 1.0]" in capsys.readouterr().err
    assert not out.exists()  # refused before anything was written
