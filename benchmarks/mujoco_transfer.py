"""docs/mujoco.md's Transfer table: runs' last policies and the PD baseline on the embedded
simulator and on MuJoCo (nominal, platform collision, ``robust`` and ``harsh`` conditions).

    python benchmarks/mujoco_transfer.py runs/sac_s0 runs/sac_s1 ... [--episodes 100] [--seed 1] \\
        [--out FILE.json]

Each column is what ``uavland eval DIR --episodes 100 --seed 1 [--backend mujoco ...]`` measures
for the run's last policy (``policy.npz``; the same starts, task, drawn conditions and functions:
``run.fly`` and ``evaluate_on_mujoco``), with all the runs' policies and one PD baseline flown in
one call per column instead of one ``uavland eval`` per run and column. Prints one JSON line per
(column, policy) as it goes and writes all of them to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax

from uavland import baselines, evaluation, policy
from uavland.agents import fast, run
from uavland.task.randomization import from_options
from uavland.transfer import evaluate_on_mujoco

COLUMNS = {  # name: (platform_collision, randomization preset); None: the embedded simulator
    "embedded": None,
    "mujoco": (False, None),
    "mujoco, platform collision": (True, None),
    "mujoco, robust": (False, "robust"),
    "mujoco, harsh": (False, "harsh"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--columns", nargs="+", default=list(COLUMNS))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()

    configs = [run.read_config(d) for d in args.runs]
    task = configs[0].task
    if any(c.task != task for c in configs):
        raise SystemExit("the runs' tasks differ: their starts and measures would too")
    policies = {}
    for directory, config in zip(args.runs, configs, strict=True):
        trained = policy.load_policy(directory)
        run.check_config_digest(directory, config, trained.meta, policy.FILENAME)
        policies[str(directory)] = trained
    policies["pd"] = baselines.PDLandingController(max_horizontal_speed=task.max_horizontal_speed)
    params = fast.env_params(configs[0])  # the nominal task (every evaluation's), as `uavland eval`
    starts = evaluation.default_starts(params, jax.random.PRNGKey(args.seed), args.episodes)

    results = {}
    for column in args.columns:
        began = time.perf_counter()
        if COLUMNS[column] is None:
            results[column] = {
                name: evaluation.summarize(run.fly(pol, params, starts)) for name, pol in policies.items()
            }
        else:
            collision, preset = COLUMNS[column]
            conditions = from_options(preset)
            results[column] = evaluate_on_mujoco(policies, starts, task, collision, conditions, args.seed)
        for name, measures in results[column].items():
            print(json.dumps({"column": column, "policy": name, **measures}), flush=True)
        print(f"# {column}: {time.perf_counter() - began:.0f} s", flush=True)
    if args.out:
        args.out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
