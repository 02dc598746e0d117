"""Run a sweep (algorithms x seeds) on local processes or on a Ray cluster, resumably: the plan of
calls, their retries and the results file (where they run: ``executors``; the status line:
``progress``).

The unit of work is a *call*: several seeds of one algorithm trained together by
``runs.train_seeds`` (one compiled, vmapped loop on the agents' fast path). Calls go to a pool of
worker processes (``workers``, default: one per core) or, with ``ray_address``, to Ray tasks. A
call that fails is reported (``failures`` in results.json) and submitted again, up to
``retries`` times; only then is the sweep declared failed, with the runs that did finish kept.

Every finished run is written at once to ``DIR/runs/<algo>/seed<k>.json``; ``resume`` reads the
sweep's ``DIR/sweep.json`` and trains only the runs that have no file yet.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import time
import traceback
from pathlib import Path
from typing import Any

from uavland.experiments import results
from uavland.experiments.executors import InlineExecutor, LocalExecutor, RayExecutor
from uavland.experiments.progress import Progress, clock
from uavland.experiments.runs import RunResult, Schedule, is_reference


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    schedule: Schedule = Schedule()
    #: Per-algorithm hyperparameter overrides (``{"sac": {"agent.alpha": 0.1}}``).
    options: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: Seeds of one algorithm trained in one call (vmapped); 0 means all of them.
    seeds_per_call: int = 0
    #: Times a failed call is submitted again before the sweep gives up on it.
    retries: int = 2

    def __post_init__(self):
        if not self.algos:
            raise ValueError("a sweep needs at least one algorithm")
        if len(set(self.algos)) != len(self.algos):
            raise ValueError(f"algorithms listed twice: {list(self.algos)}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must be distinct and at least one, got {list(self.seeds)}")
        unknown = sorted(set(self.options) - set(self.algos))
        if unknown:
            raise KeyError(f"options given for {unknown}, which are not in the sweep {list(self.algos)}")
        if self.seeds_per_call < 0 or self.retries < 0:
            raise ValueError(
                f"seeds_per_call and retries must be >= 0, got {self.seeds_per_call} and {self.retries}"
            )

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SweepConfig:
        return cls(
            algos=tuple(d["algos"]), seeds=tuple(d["seeds"]), schedule=Schedule(**d["schedule"]),
            options=d.get("options", {}), seeds_per_call=d.get("seeds_per_call", 0),
            retries=d.get("retries", 2),
        )  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Call:
    algo: str
    seeds: tuple[int, ...]

    @property
    def label(self) -> str:
        return f"{self.algo}[seeds {','.join(map(str, self.seeds))}]"


def safe_name(algo: str) -> str:
    """A directory name for an algorithm (custom trainers are named ``module:function``)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", algo)


def run_path(out: Path, algo: str, seed: int) -> Path:
    return out / "runs" / safe_name(algo) / f"seed{seed}.json"


def plan(config: SweepConfig, done: set[tuple[str, int]], workers: int = 1) -> list[Call]:
    """The calls still to make: learners before the (cheap) reference policies, most seeds first.

    With ``seeds_per_call=0`` each learner trains all its seeds in one call, except that when the
    learners do not divide evenly among the workers, the last ones are split across the workers:
    5 learners on 2 workers run as 4 five-seed calls and then 3 + 2 seeds side by side, instead of
    one five-seed call alone on a pool with idle workers."""
    todo = {a: [s for s in config.seeds if (a, s) not in done] for a in config.algos}
    learners = [a for a in config.algos if todo[a] and not is_reference(a)]
    tail = len(learners) % workers if workers > 1 and not config.seeds_per_call else 0
    split = set(learners[len(learners) - tail :]) if tail else set()
    calls = []
    for algo, seeds in todo.items():
        whole = math.ceil(len(seeds) / workers) if algo in split else len(seeds)
        size = config.seeds_per_call or whole or 1
        calls += [Call(algo, tuple(seeds[i : i + size])) for i in range(0, len(seeds), size)]
    return sorted(calls, key=lambda c: (is_reference(c.algo), -len(c.seeds)))


def sweep(
    config: SweepConfig,
    out: str | Path,
    workers: int | None = None,
    ray_address: str | None = None,
    resume: bool = False,
    stream=None,
) -> dict[str, Any]:
    """Train every (algorithm, seed) of ``config`` not yet in ``out`` and write ``out/results.json``.

    ``workers``: local processes (default one per core; 1 runs in this process). ``ray_address``:
    run on that Ray cluster instead. ``resume``: continue the sweep already in ``out``."""
    out = Path(out)
    if (out / "sweep.json").exists() and not resume:
        raise ValueError(f"{out} already holds a sweep: resume it with --resume {out} or pick another --out")
    out.mkdir(parents=True, exist_ok=True)
    results.write_json(out / "sweep.json", config.to_dict())
    done = {(a, s) for a in config.algos for s in config.seeds if run_path(out, a, s).exists()}
    total = len(config.algos) * len(config.seeds)

    failures: list[dict[str, Any]] = []
    if (out / "failures.json").exists():
        failures = json.loads((out / "failures.json").read_text())
    began, cpu_s = time.perf_counter(), 0.0
    workers = workers or default_workers()
    if ray_address:
        executor = RayExecutor(ray_address)
    else:
        executor = InlineExecutor() if workers == 1 else LocalExecutor(workers)
    calls = plan(config, done, executor.workers)
    progress = Progress(total, len(done), executor.workers, stream)
    attempts = {c: 0 for c in calls}
    pending: dict[Any, Call] = {}

    queue = list(calls)  # held here, not in the executor, so that "running" means running

    def fill() -> None:
        while queue and len(pending) < executor.workers:
            call = queue.pop(0)
            progress.begin(call.label)
            pending[executor.submit(call, config.schedule, config.options.get(call.algo, {}))] = call

    def show(event: str = "") -> None:
        progress.running = {c.label for c in pending.values()}
        progress.queued = len(queue)
        progress.show(event)

    try:
        fill()
        show()
        while pending or queue:
            ready = executor.wait(list(pending))
            if not ready:  # nothing finished for a while: refresh the time line
                show()
            for future in ready:
                call = pending.pop(future)
                try:
                    finished = executor.result(future)
                except Exception as err:  # noqa: BLE001 - any failure of a run is reported, then retried
                    attempts[call] += 1
                    progress.started.pop(call.label, None)
                    failures.append({
                        "algo": call.algo, "seeds": list(call.seeds), "attempt": attempts[call],
                        "error": f"{type(err).__name__}: {err}".strip()[:2000],
                        "traceback": traceback.format_exc()[-4000:],
                    })  # fmt: skip
                    results.write_json(out / "failures.json", failures)
                    again = attempts[call] <= config.retries
                    what = "retrying" if again else "giving up"
                    error = failures[-1]["error"]
                    if again:
                        executor.restart_if_broken()
                        queue.insert(0, call)
                    fill()
                    show(f"FAILED {call.label} (attempt {attempts[call]}): {error}; {what}")
                    continue
                for run in finished:
                    path = run_path(out, run["algo"], run["seed"])
                    path.parent.mkdir(parents=True, exist_ok=True)
                    results.write_json(path, run)
                progress.finish(call.label, len(finished))
                cpu_s += finished[0].get("cpu_s", 0.0)  # one call's CPU time, shared by its seeds
                fill()
                show(f"done {call.label} in {clock(finished[0]['wall_clock_s'])}")
    finally:
        executor.close()
        progress.close()

    wall = time.perf_counter() - began
    runs = [RunResult.from_dict(json.loads(run_path(out, a, s).read_text()))
            for a in config.algos for s in config.seeds if run_path(out, a, s).exists()]  # fmt: skip
    earlier = out / "results.json"
    previous = results.load(earlier) if resume and earlier.exists() else {}
    data = results.build(runs, config.to_dict(), previous.get("wall_clock_s", 0.0) + wall, failures)
    data["cpu_s"] = previous.get("cpu_s", 0.0) + cpu_s
    data["complete"] = len(runs) == total
    data["machine"] = {"executor": "ray" if ray_address else "local", "workers": executor.workers,
                       "cpus": os.cpu_count()}  # fmt: skip
    results.write_json(out / "results.json", data)
    if not data["complete"]:
        missing = sorted({f"{a}/seed{s}" for a in config.algos for s in config.seeds} -
                         {f"{r.algo}/seed{r.seed}" for r in runs})
        raise RuntimeError(f"{len(missing)} run(s) failed after {config.retries} retries: {missing}; "
                           f"see {out / 'failures.json'}; the others are in {out / 'results.json'}")
    return data


def load_config(out: str | Path) -> SweepConfig:
    path = Path(out) / "sweep.json"
    if not path.exists():
        raise FileNotFoundError(f"no sweep to resume in {out} (no sweep.json)")
    return SweepConfig.from_dict(json.loads(path.read_text()))


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


__all__ = ["SweepConfig", "Call", "sweep", "load_config", "plan"]
