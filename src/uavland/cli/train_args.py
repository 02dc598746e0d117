"""What the training commands (``uavland train``, ``uavland ros train``) read from their command
lines the same way: the run's config, the checks of ``--resume`` and ``--start-over``, and a vehicle
backend's ``--backend-option KEY=VALUE`` options. One module both import, so neither imports the
other."""

from __future__ import annotations

import json


def build_config(args):
    from uavland.agents import config as cfg

    values = cfg.load_file(args.config) if args.config else {}
    preset = getattr(args, "preset", None)
    if preset is not None:
        from uavland.agents import presets

        algo = getattr(args, "algo", None) or values.get("algo", cfg.TrainConfig.algo)
        named = [f"{k}={json.dumps(v)}" for k, v in presets.overrides(preset, algo).items()]
        values = cfg.apply_overrides(values, named)
    values = cfg.apply_overrides(values, args.overrides)
    for key in ("algo", "episodes", "seed", "env"):
        if getattr(args, key, None) is not None:
            values[key] = getattr(args, key)
    if "episodes" not in values:
        values["episodes"] = cfg.TrainConfig.episodes
    return cfg.from_dict(values)


def check_resume_args(args) -> None:
    """A resumed run takes its config from DIR/config.json: only --episodes may change."""
    given = (args.out, args.config, args.overrides, args.algo, args.seed, args.env)
    if any(v is not None and v != [] for v in given):
        raise ValueError("--resume DIR takes its config from DIR/config.json; only --episodes may change")


def check_start_over(args) -> None:
    if args.start_over and args.resume is None:
        raise ValueError("--start-over goes with --resume DIR (a run whose checkpoint is missing)")


def backend_options(items: list[str], **defaults) -> dict:
    """``KEY=VALUE`` strings as a vehicle backend's options (values parsed as JSON when they are JSON)."""
    options = dict(defaults)
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--backend-option must be KEY=VALUE, got {item!r}")
        try:  # numbers, lists, true/false as JSON; anything else (a name, a namespace) as text
            options[key] = json.loads(value)
        except json.JSONDecodeError:
            options[key] = value
    return options
