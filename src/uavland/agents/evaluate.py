"""A run folder's policies flown against the baselines: the table ``uavland eval`` prints.

``evaluate_run(directory, episodes, seed, ...)`` flies the run's last policy (``policy.npz``), its
best-evaluated one where saved, and the task's baselines on the same fresh starts: on the embedded
simulator, optionally under a ``uavland.task.realism`` preset (every policy on the same draws), or
on MuJoCo (``uavland.transfer``, docs/mujoco.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax

from uavland import baselines, evaluation, policy
from uavland.agents import fast, run
from uavland.envs.tasks import ENV_IDS
from uavland.struct import replace
from uavland.task import realism as rl


def evaluate_run(
    directory: Path,
    episodes: int,
    seed: int,
    backend: str = "embedded",
    platform_collision: bool = False,
    randomization: str | None = None,
    env: str | None = None,
    realism: str = "off",
) -> dict[str, dict[str, float]]:
    """Every policy of the run and the baselines on ``episodes`` default starts of the run's task,
    or of ``env`` (another task: e.g. a static policy on the moving platform), under the
    ``realism`` preset (docs/realism.md; each episode's draws from ``seed``, the same for every
    policy)."""
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    config = run.read_config(directory)
    trained = policy.load_policy(directory)
    run.check_config_digest(directory, config, trained.meta, policy.FILENAME)
    flown = config if env is None else dataclasses.replace(config, env=env)
    params = fast.env_params(flown)
    starts = evaluation.default_starts(params, jax.random.PRNGKey(seed), episodes)
    policies = {config.algo: trained}
    if (directory / policy.BEST_FILENAME).is_file():
        # Chosen on the training evaluations' starts (seed 0); measured here on others: unbiased.
        best = policy.load_policy(directory, best=True)
        run.check_config_digest(directory, config, best.meta, policy.BEST_FILENAME)
        policies[f"{config.algo} (best)"] = best
    policies |= baselines.for_task(flown.env != ENV_IDS[0], config.task.max_horizontal_speed)
    if backend == "mujoco" and flown.env != ENV_IDS[0]:
        raise ValueError(f"--backend mujoco flies {ENV_IDS[0]} only, not {flown.env}")
    if realism != "off" and flown.env != ENV_IDS[0]:
        raise ValueError(f"--realism {realism} is for {ENV_IDS[0]} only, not {flown.env}")
    preset = rl.from_options(realism)  # None for "off"
    if backend == "mujoco":  # transfer: the same policies and starts on MuJoCo (docs/mujoco.md)
        from uavland.task.randomization import from_options
        from uavland.transfer import evaluate_on_mujoco

        conditions = from_options(randomization)
        return evaluate_on_mujoco(
            policies, starts, config.task, platform_collision, conditions, seed, realism=preset
        )
    if platform_collision or randomization is not None:
        raise ValueError("--platform-collision and --randomization need --backend mujoco")
    if preset is None:
        return {name: evaluation.summarize(run.fly(pol, params, starts)) for name, pol in policies.items()}
    params = replace(params, realism=preset)
    keys = evaluation.condition_keys(jax.random.PRNGKey(seed), episodes)
    return {
        name: evaluation.summarize(run.fly(pol, params, starts, keys=keys)) for name, pol in policies.items()
    }

