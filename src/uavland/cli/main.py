"""Entry point of the ``uavland`` command.

Each subcommand lives in its own module under ``uavland.cli`` with two functions:
``add_parser(subparsers)`` (declares it, sets ``func``) and the function it runs. Modules are
listed in ``COMMANDS``; adding a command is one line here.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: Subcommand modules, in the order ``uavland --help`` lists them.
COMMANDS = [
    "uavland.cli.task_commands",
    "uavland.cli.agent_commands",
    "uavland.cli.compare_commands",
    "uavland.cli.ros_commands",
    "uavland.cli.mavlink_commands",
    "uavland.cli.render_commands",
]


def _version() -> str:
    from uavland import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavland",
        description="Train, evaluate and fly RL policies that land a PX4 quadrotor on a platform.",
    )
    parser.add_argument("--version", action="version", version=f"uavland {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return parser


#: Where the commands keep JAX's persistent compilation cache, so that a second ``uavland train``
#: with the same config does not compile again: $UAVLAND_JAX_CACHE, else ~/.cache/uavland/jax
#: ("off" disables it). Entries are XLA executables keyed by JAX on the program and its flags.
def compilation_cache_dir() -> str | None:
    import os

    where = os.environ.get(
        "UAVLAND_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "uavland", "jax")
    )
    return None if where == "off" else where


def enable_compilation_cache() -> None:
    """Point JAX at ``compilation_cache_dir()`` (nothing if it is "off")."""
    where = compilation_cache_dir()
    if where is None:
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", where)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)  # only what is worth it


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    enable_compilation_cache()
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, KeyError, FileNotFoundError) as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"uavland {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
