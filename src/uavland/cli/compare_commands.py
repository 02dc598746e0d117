"""``uavland compare``: the paper's experiment (Figs. 5-7), every algorithm x seed under the same
schedule, with statistics, figures and a report (``uavland.experiments``)."""

from __future__ import annotations

import json

from uavland.agents.names import COMPARISON
from uavland.baselines import STATIC as REFERENCES
from uavland.envs.tasks import ENV_IDS

DEFAULT_ALGOS = ",".join(COMPARISON)


def add_parser(sub) -> None:
    from uavland.experiments.schedule import Schedule

    default = Schedule()
    p = sub.add_parser(
        "compare",
        help="train several algorithms x seeds under identical conditions; results.json, figures, REPORT.md",
        description="Reproduce the paper's comparison: train every (algorithm, seed), evaluate on a fixed "
        "schedule, write DIR/results.json, figures (PNG+SVG) and DIR/REPORT.md.",
    )
    p.add_argument("--algos", default=DEFAULT_ALGOS,
                   help=f"comma-separated algorithms (default {DEFAULT_ALGOS}); also {', '.join(REFERENCES)} "
                   "(references) or package.module:function")  # fmt: skip
    p.add_argument("--episodes", type=int, default=default.episodes,
                   help=f"training episodes per run (default {default.episodes})")  # fmt: skip
    p.add_argument("--seeds", type=int, default=5, help="seeds per algorithm: 0..N-1 (default 5)")
    p.add_argument("--eval-every", type=int, default=None,
                   help=f"episodes between evaluations (default {default.eval_every})")  # fmt: skip
    p.add_argument("--eval-episodes", type=int, default=None,
                   help=f"episodes per evaluation (default {default.eval_episodes})")  # fmt: skip
    p.add_argument("--out", help="output directory (new)")
    p.add_argument("--resume", metavar="DIR", help="continue the sweep in DIR: skip finished runs")
    p.add_argument("--report", metavar="DIR",
                   help="only redraw the figures and REPORT.md of DIR from its results.json")  # fmt: skip
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument(
        "--seeds-per-call",
        type=int,
        default=0,
        help="seeds of one algorithm trained in one compiled call (default 0: all, except that "
        "learners left over when they do not divide among the workers are split across them)",
    )
    p.add_argument("--retries", type=int, default=2, help="resubmissions of a failed call (default 2)")
    p.add_argument(
        "--ray-address",
        default=None,
        help="run the calls as tasks on this Ray cluster ('auto' or host:port); needs uavland[ray]",
    )
    p.add_argument("--preset", default=None, metavar="NAME",
                   help="a named configuration for every learner (paper: the paper's comparison as it "
                   "first ran here, 64-unit layers and one-step targets); --set applies on top")  # fmt: skip
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="ALGO:KEY=VALUE",
        help="hyperparameter override for one algorithm, e.g. sac:agent.critic_lr=3e-4 (repeatable)",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="ALGO:KEY=V1,V2",
        help="sweep a hyperparameter: adds the variant ALGO@KEY=V per value (repeatable)",
    )
    p.add_argument("--env", choices=ENV_IDS, default=ENV_IDS[0],
                   help=f"the task every learner trains and is evaluated on (default {ENV_IDS[0]}; the "
                   f"references {' and '.join(REFERENCES)} fly the static task only)")  # fmt: skip
    p.add_argument("--realism", default=None, metavar="PRESET[,PRESET...]",
                   help="after training, test every run's final policy under these realism presets "
                   "(off, sitl, field; docs/realism.md) on eval-episodes fresh starts (seed 1, the same "
                   "draws for every run); writes REALISM.md. Training under a preset is --set "
                   "ALGO:realism=PRESET (or --grid ALGO:realism=off,sitl); the periodic evaluations "
                   "stay nominal, as in train")  # fmt: skip
    p.set_defaults(func=run_compare)


def _split_override(item: str, flag: str) -> tuple[str, str, str]:
    left, eq, value = item.partition("=")
    algo, sep, key = left.rpartition(":")  # the last colon: ALGO may be package.module:function
    if not (eq and sep and algo and key):
        raise ValueError(f"{flag} must look like ALGO:KEY=VALUE (e.g. sac:agent.alpha=0.1), got {item!r}")
    return algo.strip(), key.strip(), value


def _parse_value(raw: str):
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


def build_config(args):
    from uavland.baselines import canonical
    from uavland.experiments.runs import variant
    from uavland.experiments.schedule import Schedule
    from uavland.experiments.sweep import SweepConfig

    algos = [canonical(a.strip()) for a in args.algos.split(",") if a.strip()]  # a new sweep: one name each
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    options: dict[str, dict] = {}
    if getattr(args, "preset", None) is not None:
        from uavland.agents import presets
        from uavland.agents.names import VARIANTS
        from uavland.experiments.runs import is_learner

        options = {
            algo: presets.overrides(args.preset, VARIANTS.get(algo, (algo, None))[0])
            for algo in algos
            if is_learner(algo)
        }
    if getattr(args, "env", ENV_IDS[0]) != ENV_IDS[0]:  # a TrainConfig key of every learner
        from uavland.experiments.runs import is_learner

        references = [algo for algo in algos if not is_learner(algo)]
        if references:
            raise ValueError(f"--env {args.env}: the references {references} fly {ENV_IDS[0]} only; "
                             "leave them out of --algos")  # fmt: skip
        options = {algo: {**options.get(algo, {}), "env": args.env} for algo in algos}
    for item in args.set:
        algo, key, value = _split_override(item, "--set")
        if algo not in algos:
            raise ValueError(f"--set {item!r}: {algo!r} is not in --algos {algos}")
        options.setdefault(algo, {})[key] = _parse_value(value)
    for item in args.grid:
        algo, key, values = _split_override(item, "--grid")
        if algo not in algos:
            raise ValueError(f"--grid {item!r}: {algo!r} is not in --algos {algos}")
        for raw in values.split(","):
            entry = variant(algo, f"{key.split('.')[-1]}={raw}")
            algos.append(entry)
            options[entry] = {**options.get(algo, {}), key: _parse_value(raw)}
    if getattr(args, "realism", None):  # a test of every run after training (experiments.runs)
        from uavland.cli.agent_commands import REALISM_PRESETS
        from uavland.experiments.runs import REALISM_TESTS

        presets = [p.strip() for p in args.realism.split(",") if p.strip()]
        unknown = [p for p in presets if p not in REALISM_PRESETS]
        if unknown or not presets:
            raise ValueError(f"--realism takes presets of {list(REALISM_PRESETS)}, got {args.realism!r}")
        custom = [algo for algo in algos if ":" in algo]
        if custom:
            raise ValueError(f"--realism tests uavland's learners and references, not {custom}")
        if getattr(args, "env", ENV_IDS[0]) != ENV_IDS[0]:
            raise ValueError(f"--realism is for {ENV_IDS[0]} only, not --env {args.env}")
        options = {algo: {**options.get(algo, {}), REALISM_TESTS: presets} for algo in algos}
    schedule = Schedule(
        episodes=args.episodes,
        **{k: v for k, v in (("eval_every", args.eval_every), ("eval_episodes", args.eval_episodes)) if v},
    )
    _check_before_training(algos, schedule, options)
    return SweepConfig(algos=tuple(dict.fromkeys(algos)), seeds=tuple(range(args.seeds)), schedule=schedule,
                       options=options, seeds_per_call=args.seeds_per_call, retries=args.retries)  # fmt: skip


def _check_before_training(algos: list[str], schedule, options: dict[str, dict]) -> None:
    """Everything the sweep will need, checked before anything trains: the report's measures
    (episodes to solve needs enough evaluation episodes) and every learner's full config."""
    from uavland.experiments.runs import agent_config, is_learner, split_variant
    from uavland.experiments.stats import MIN_EVAL_EPISODES

    if schedule.eval_episodes < MIN_EVAL_EPISODES:
        raise ValueError(
            f"--eval-episodes must be >= {MIN_EVAL_EPISODES} (episodes to solve, docs/spec.md, section 5), "
            f"got {schedule.eval_episodes}"
        )
    for algo in algos:
        if is_learner(algo):
            agent_config(split_variant(algo)[0], schedule, options.get(algo, {}))


def run_compare(args) -> int:
    from pathlib import Path

    from uavland.experiments import results, sweep
    from uavland.experiments.runs import resolve

    if sum(map(bool, (args.out, args.resume, args.report))) != 1:
        raise ValueError("give exactly one of --out DIR (a new sweep), --resume DIR or --report DIR")
    if args.report:
        out = Path(args.report)
        if not (out / "results.json").exists():
            raise FileNotFoundError(f"no results.json in {out}")
        data = results.load(out / "results.json")
        return _write_outputs(data, out)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.resume:
        out = Path(args.resume)
        config = sweep.load_config(out)
    else:
        out = Path(args.out)
        config = build_config(args)
    for algo in config.algos:
        resolve(algo)  # fail now, not in a worker, on a misspelt algorithm
    try:
        data = sweep.sweep(
            config, out, workers=args.workers, ray_address=args.ray_address, resume=bool(args.resume)
        )
    except RuntimeError as err:
        print(f"uavland compare: {err}")
        data = results.load(out / "results.json")
        if not data["runs"]:
            return 1
    return _write_outputs(data, out)


def _write_outputs(data, out) -> int:
    from uavland.experiments import figures, report, results

    written = figures.write_all(results.runs_of(data), out)
    path = report.write(data, out, [p.name for p in written])
    table = realism_table(results.runs_of(data))
    if table:
        (out / REALISM_FILE).write_text(table)
        print(f"wrote {out / REALISM_FILE}")
    print(
        f"wrote {path} and {len(written)} figure files from {out / 'results.json'}; "
        f"sweep wall clock {data['wall_clock_s'] / 60:.1f} min"
    )
    return 0 if data.get("complete", True) else 1


REALISM_FILE = "REALISM.md"


def realism_table(runs) -> str:
    """``uavland compare --realism``'s table (markdown): per algorithm and preset, the final
    policies' success and red-zone rates pooled over seeds with 95 % Wilson intervals, and each
    seed's; empty when no run was tested."""
    from uavland.evaluation import wilson_interval

    cells: dict[tuple[str, str], list[dict]] = {}
    for run in runs:
        for preset, measures in getattr(run, "realism_tests", {}).items():
            cells.setdefault((run.algo, preset), []).append(measures)
    if not cells:
        return ""
    lines = [
        "# Final policies under realism presets",
        "",
        "Each run's final policy on the same fresh starts and draws (`uavland eval --seed 1 "
        "--realism PRESET`'s); rates pooled over seeds with 95 % Wilson intervals, then each seed's.",
        "",
        "| algorithm | flown under | seeds | success | red zone | success per seed | red zone per seed |",
        "|---|---|---|---|---|---|---|",
    ]
    for (algo, preset), rows in cells.items():
        n = sum(r["episodes"] for r in rows)
        text = []
        for measure in ("success_rate", "red_zone_rate"):
            k = sum(round(r[measure] * r["episodes"]) for r in rows)
            low, high = wilson_interval(k, n)
            text.append(f"{k / n:.2f} [{low:.2f}, {high:.2f}]")
        per_seed = [" / ".join(f"{r[m]:.2f}" for r in rows) for m in ("success_rate", "red_zone_rate")]
        lines.append(f"| {algo} | {preset} | {len(rows)} | {' | '.join(text + per_seed)} |")
    return "\n".join(lines) + "\n"


__all__ = ["add_parser", "run_compare", "build_config"]
