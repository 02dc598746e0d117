"""``uavland ros train``: train through ROS with the agents' general training path.

The agents' Gymnasium loop (``uavland.agents.general.train_gym``) on
``LandingEnv(backend="ros")``: against ``uavland ros sim-node --clock lockstep`` as fast as the
machine allows, or against PX4 SITL / a vehicle in real time, as the paper trained. The same
path serves the MAVLink plug (``backend="mavlink"``, ``uavland train --backend mavlink``): a run
folder then holds ``mavlink.json`` instead of ``ros.json``.

The run folder: ``config.json`` (the ``TrainConfig``), ``ros.json`` (the backend options),
``episodes.jsonl`` (one line per episode, written as it ends), ``checkpoint.npz`` (agent,
optimiser states, replay buffer, RNG key, episodes done: written atomically after every
``checkpoint_every`` episodes, default every one) and ``policy.npz`` beside it
(``uavland.policy.load_policy``; ``uavland ros policy-node DIR`` flies it). If the vehicle fails
(``BackendError``: it stopped publishing, left OFFBOARD...), both are written as of the last
finished episode, the reason is printed, and the exit code is 4; ``resume`` (``uavland train
--resume DIR``) goes on from there once the vehicle is back.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from uavland.backends.base import EXIT_VEHICLE, BackendError

ROS_OPTIONS = "ros.json"
#: The vehicle backends trained through this path, each with the file of its options in a run folder.
OPTIONS_FILES = {"ros": ROS_OPTIONS, "mavlink": "mavlink.json"}


def _save(out: Path, config, state) -> None:
    """The checkpoint and the deterministic policy, as of ``state``."""
    from uavland.agents import checkpoint, run
    from uavland.agents.config import to_dict

    episodes = int(state.episodes)
    meta = {"algo": config.algo, "config": to_dict(config), run.DIGEST_KEY: run.config_digest(config),
            "episodes_done": episodes, "path": "general"}  # fmt: skip
    checkpoint.save(out / run.CHECKPOINT, state, meta)
    run.save_policy(out, run.to_policy(config, state.agent, episodes))


def is_ros_run(directory: str | Path) -> bool:
    return (Path(directory) / ROS_OPTIONS).is_file()


def run_backend(directory: str | Path) -> str | None:
    """The backend a run folder was trained through on this path ("ros", "mavlink"), or None."""
    return next((b for b, name in OPTIONS_FILES.items() if (Path(directory) / name).is_file()), None)


def train(
    config, out: str | Path, backend_options: dict, checkpoint_every: int = 1, backend: str = "ros"
) -> int:
    """Train ``config`` through ``backend`` into a new folder ``out``; 0 when done, ``EXIT_VEHICLE``
    when the vehicle failed."""
    from uavland.agents import checkpoint, run
    from uavland.agents.config import to_dict

    out = Path(out)
    if (out / run.CONFIG).exists():
        raise FileExistsError(f"{str(out)!r} already holds a run: resume it (--resume) or pick a new --out")
    options = {"platform_center": config.task.platform_center, **backend_options}  # the task's platform
    if backend not in OPTIONS_FILES:
        raise ValueError(f"backend must be one of {sorted(OPTIONS_FILES)}, got {backend!r}")
    env = _connect(config, options, backend)  # first the vehicle's link: none leaves no half-made run
    if env is None:
        return EXIT_VEHICLE
    out.mkdir(parents=True, exist_ok=True)
    checkpoint.atomic_write_bytes(out / run.CONFIG, json.dumps(to_dict(config), indent=2).encode())
    checkpoint.atomic_write_bytes(out / OPTIONS_FILES[backend], json.dumps(options, indent=2).encode())
    return _train(env, config, out, None, checkpoint_every, backend)


def resume(
    out: str | Path,
    episodes: int | None = None,
    backend_options: dict | None = None,
    checkpoint_every: int = 1,
    start_over: bool = False,
) -> int:
    """Continue the ROS run in ``out`` from its checkpoint (``episodes`` extends it; ``backend_options``
    override those in ros.json, e.g. another namespace). Without a checkpoint but with logged
    episodes, refused unless ``start_over``."""
    from uavland.agents import checkpoint, general, run
    from uavland.agents.config import from_dict, to_dict

    out = Path(out)
    checkpoint.remove_stale_temporaries(out)  # of writes killed mid-way
    config = run.read_config(out)
    if episodes is not None:
        config = from_dict({**to_dict(config), "episodes": episodes})
    backend = run_backend(out) or "ros"
    options = {**json.loads((out / OPTIONS_FILES[backend]).read_text()), **(backend_options or {})}
    template = general.init_state(config, *_sizes())
    if (out / run.CHECKPOINT).exists():
        state, meta = checkpoint.load(out / run.CHECKPOINT, template)
        if meta.get("path") != "general":
            raise checkpoint.CheckpointError(
                f"{str(out / run.CHECKPOINT)!r} is not a checkpoint of a {backend} run (general path)"
            )
        run.check_same_run(meta["config"], config, out / run.CHECKPOINT)
    else:  # the vehicle failed before the first episode ended; or the checkpoint was lost
        run.start_over_or_refuse(out, start_over)
        state = template
    general.check_progress(state, config)  # before config.json is rewritten
    env = _connect(config, options, backend)
    if env is None:
        return EXIT_VEHICLE
    checkpoint.atomic_write_bytes(out / run.CONFIG, json.dumps(to_dict(config), indent=2).encode())
    return _train(env, config, out, state, checkpoint_every, backend)


def _sizes() -> tuple[int, int]:
    from uavland.task.landing import ACTION_SIZE, OBSERVATION_SIZE

    return OBSERVATION_SIZE, ACTION_SIZE


def _connect(config, options: dict, backend: str):
    from uavland.envs.gym_env import LandingEnv

    try:
        return LandingEnv(backend=backend, task=config.task, backend_options=options)
    except BackendError as err:
        print(f"uavland {backend} train: {err}", file=sys.stderr, flush=True)
        return None


def _train(env, config, out: Path, start, checkpoint_every: int, backend: str = "ros") -> int:
    from tqdm import tqdm

    from uavland.agents import general, run, run_log

    done = 0 if start is None else int(start.episodes)
    run_log.keep_records(out / run_log.EPISODES, done)  # records past the checkpoint are redone
    log = (out / run_log.EPISODES).open("a")
    # A progress bar when a person watches (stderr is a terminal); the JSON lines go to stdout either way.
    bar = tqdm(total=config.episodes, initial=done, unit="ep", desc=f"{config.algo} via {backend}",
               disable=not sys.stderr.isatty())  # fmt: skip

    def on_episode(record: dict) -> None:
        log.write(json.dumps(record) + "\n")
        log.flush()
        tqdm.write(json.dumps(record), file=sys.stdout)
        sys.stdout.flush()
        bar.set_postfix(ret=f"{record['episode_return']:.0f}", steps=record["length"])
        bar.update(1)

    saved = []  # the last state saved: train_gym saves the last finished episode's before it re-raises

    def save(state) -> None:
        _save(out, config, state)
        saved[:] = [state]

    try:
        general.train_gym(env, config, on_episode, start=start, checkpoint_every=checkpoint_every,
                          on_checkpoint=save)  # fmt: skip
    except BackendError as err:
        print(f"uavland {backend} train: stopped after {int(saved[-1].episodes)} episodes (checkpoint in "
              f"{out / run.CHECKPOINT}; `uavland train --resume {out}` goes on): {err}",
              file=sys.stderr, flush=True)  # fmt: skip
        return EXIT_VEHICLE
    finally:
        bar.close()
        env.close()
        log.close()
    return 0
