"""``uavland ros train``: train through ROS with the agents' general training path.

The agents' Gymnasium loop (``uavland.agents.general.train_gym``) on
``LandingEnv(backend="ros")``: against ``uavland ros sim-node --clock lockstep`` as fast as the
machine allows, or against PX4 SITL / a vehicle in real time, as the paper trained.

The run folder: ``config.json`` (the ``TrainConfig``), ``ros.json`` (the backend options),
``episodes.jsonl`` (one line per episode, written as it ends), and at the end
``agent_checkpoint.npz`` (the agent's parameters and optimiser states) and ``policy.npz``
(``uavland.policy.load_policy``; ``uavland ros policy-node DIR`` flies it). If the vehicle fails
(``BackendError``: it stopped publishing, left OFFBOARD...), both files are written from the agent
as it was, the reason is printed, and the exit code is 4.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from uavland.backends.base import BackendError

EXIT_VEHICLE = 4
CHECKPOINT = "agent_checkpoint.npz"
EPISODES = "episodes.jsonl"


def save(out: Path, config, agent, episodes: int) -> None:
    """The agent's checkpoint and its deterministic policy."""
    from uavland.agents import checkpoint, run
    from uavland.agents.config import to_dict

    meta = {"algo": config.algo, "config": to_dict(config), "episodes_done": episodes, "path": "general"}
    checkpoint.save(out / CHECKPOINT, agent, meta)
    run.save_policy(out, run.to_policy(config, agent, episodes))


def train(config, out: str | Path, backend_options: dict) -> int:
    """Train ``config`` through ROS into ``out``; 0 when done, ``EXIT_VEHICLE`` when the vehicle failed."""
    from uavland.agents import checkpoint, general
    from uavland.agents.config import to_dict
    from uavland.envs.gym_env import LandingEnv

    out = Path(out)
    if (out / "config.json").exists():
        raise FileExistsError(f"{str(out)!r} already holds a run: pick a new --out")
    options = {"platform_center": config.task.platform_center, **backend_options}  # the task's platform
    try:  # first the vehicle's ROS link, so that a missing master leaves no half-made run folder
        env = LandingEnv(backend="ros", task=config.task, backend_options=options)
    except BackendError as err:
        print(f"uavland ros train: {err}", file=sys.stderr, flush=True)
        return EXIT_VEHICLE
    out.mkdir(parents=True, exist_ok=True)
    checkpoint.atomic_write_bytes(out / "config.json", json.dumps(to_dict(config), indent=2).encode())
    checkpoint.atomic_write_bytes(out / "ros.json", json.dumps(options, indent=2).encode())
    log = (out / EPISODES).open("a")

    def on_episode(record: dict) -> None:
        log.write(json.dumps(record) + "\n")
        log.flush()
        print(json.dumps(record), flush=True)

    try:
        result = general.train_gym(env, config, on_episode)
    except BackendError as err:
        partial = getattr(err, "partial_run", None)  # train_gym attaches the agent as it was
        if partial is not None:
            save(out, config, partial.agent, len(partial.episodes))
        where = f"checkpoint in {out / CHECKPOINT}" if partial is not None else "no checkpoint"
        print(f"uavland ros train: stopped after {len(partial.episodes) if partial else '?'} episodes "
              f"({where}): {err}", file=sys.stderr, flush=True)  # fmt: skip
        return EXIT_VEHICLE
    finally:
        env.close()
        log.close()
    save(out, config, result.agent, len(result.episodes))
    return 0
