"""``uavland baselines``: the zero-action and scripted PD policies over default starts."""

from __future__ import annotations

import json


def add_parser(sub) -> None:
    p = sub.add_parser(
        "baselines", help="evaluate the zero-action and PD baselines on the embedded simulator"
    )
    p.add_argument("--episodes", type=int, default=1000, help="default starts to fly (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start positions")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run_baselines)


def run_baselines(args) -> int:
    import jax

    from uavland import baselines, evaluation
    from uavland.envs import functional

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    params = functional.EnvParams()
    starts = evaluation.default_starts(params, jax.random.PRNGKey(args.seed), args.episodes)
    policies = {
        "zero-action": baselines.zero_action,
        "pd": baselines.PDLandingController(max_horizontal_speed=params.task.max_horizontal_speed),
    }
    results = {
        name: evaluation.summarize(evaluation.rollout(policy, params, starts))
        for name, policy in policies.items()
    }
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(evaluation.format_table(results))
    return 0
