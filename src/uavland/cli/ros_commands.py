"""``uavland ros ...``: the ROS plug's commands (docs/ros.md).

- ``uavland ros sim-node``: the embedded simulator as a MAVROS-like ROS node.
- ``uavland ros policy-node POLICY``: fly a policy against any MAVROS vehicle, in a safety envelope.
- ``uavland ros train --out DIR``: train through ROS with the agents' general training path.
- ``uavland ros env``: the shell exports that let ROS's own tools (rostopic, rosservice) find mavros_msgs.
"""

from __future__ import annotations

import sys
from pathlib import Path

from uavland.agents.names import ALGORITHMS
from uavland.cli.envelope_options import add_envelope_options
from uavland.cli.platform_options import add_platform_options, platform_path
from uavland.cli.train_args import backend_options, build_config, check_resume_args, check_start_over


def add_parser(sub) -> None:
    p = sub.add_parser("ros", help="the ROS/MAVROS plug: simulator node and policy node (docs/ros.md)")
    ros = p.add_subparsers(dest="ros_command", metavar="ROS_COMMAND")
    p.set_defaults(func=lambda args: p.print_help() or 2)

    sim = ros.add_parser("sim-node", help="serve the embedded simulator with MAVROS's topics and services")
    _common(sim)
    sim.add_argument(
        "--spawn",
        type=float,
        nargs=3,
        default=[0.0, 0.0, 0.0],
        metavar=("X", "Y", "Z"),
        help="where the vehicle rests at start, world ENU m (default 0 0 0)",
    )
    sim.add_argument(
        "--rate",
        type=float,
        default=50.0,
        help="realtime clock: physics chunks and pose messages per second (default 50)",
    )
    sim.add_argument(
        "--offboard-loss",
        choices=["hold", "land"],
        default="hold",
        help="failsafe when setpoints stop for COM_OF_LOSS_T (default hold, PX4's default)",
    )
    sim.add_argument(
        "--offboard-loss-timeout",
        type=float,
        default=1.0,
        metavar="COM_OF_LOSS_T",
        help="seconds without a setpoint before the failsafe (PX4 COM_OF_LOSS_T, default 1.0)",
    )
    sim.add_argument(
        "--no-clock-topic",
        action="store_true",
        help="lockstep: do not publish /clock (when another lockstep node on this master does)",
    )
    add_platform_options(sim, "on <parent>/uavland_sim/platform (geometry_msgs/PoseStamped)")
    sim.set_defaults(func=run_sim_node)

    pol = ros.add_parser(
        "policy-node", help="fly a trained policy (or the PD baseline) against a MAVROS vehicle"
    )
    pol.add_argument(
        "policy", help="a training run's directory (uavland.load_policy) or 'pd' for the PD baseline"
    )
    _common(pol)
    add_envelope_options(pol, start_default="the task's default start above the platform")
    pol.add_argument("--platform-param", default=None, help="ROS parameter holding the platform's [x, y, z]")
    pol.add_argument("--platform-topic", default=None, help="geometry_msgs/PoseStamped topic of the platform")
    pol.set_defaults(func=run_policy_node)

    tr = ros.add_parser("train", help="train an agent through ROS (the agents' general training path)")
    _common(tr)
    tr.add_argument("--out", type=Path, default=None, help="run folder to create")
    tr.add_argument("--resume", type=Path, default=None, metavar="DIR",
                    help="continue the ROS run in DIR from its checkpoint")  # fmt: skip
    tr.add_argument("--start-over", action="store_true",
                    help="with --resume DIR lacking checkpoint.npz: train it again from scratch")  # fmt: skip
    tr.add_argument("--algo", choices=ALGORITHMS, default=None, help="default sac")
    tr.add_argument("--episodes", type=int, default=None, help="training episodes")
    tr.add_argument("--seed", type=int, default=None, help="training seed (default 0)")
    tr.add_argument("--config", type=Path, default=None, help="a .json or .toml file of TrainConfig keys")
    tr.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a TrainConfig key, as for `uavland train`")  # fmt: skip
    tr.add_argument("--backend-option", dest="backend_options", action="append", default=[],
                    metavar="KEY=VALUE", help="a RosBackend option (docs/ros.md): timeout=5")  # fmt: skip
    tr.set_defaults(func=run_train, namespace=None, clock=None)  # None: /mavros, realtime (new runs)

    env = ros.add_parser(
        "env",
        help="print the exports that let rostopic, rosservice and rosmsg find mavros_msgs "
        '(eval "$(uavland ros env)")',
    )
    env.add_argument(
        "--python-dir",
        type=Path,
        default=Path.home() / ".cache" / "uavland" / "ros",
        metavar="DIR",
        help="where to write the generated mavros_msgs Python modules (default ~/.cache/uavland/ros)",
    )
    env.set_defaults(func=run_env)


def _common(p) -> None:
    p.add_argument("--namespace", default="/mavros", help="MAVROS namespace (default /mavros)")
    p.add_argument(
        "--clock",
        choices=["realtime", "lockstep"],
        default="realtime",
        help="realtime (PX4 SITL, a drone) or lockstep (sim-node only; default realtime)",
    )


def run_sim_node(args) -> int:
    from uavland.backends.base import EXIT_VEHICLE, BackendError
    from uavland.backends.ros import sim_node

    path = platform_path(args)
    try:
        return sim_node.run(
            args.namespace,
            args.clock,
            args.spawn,
            args.rate,
            args.offboard_loss,
            args.offboard_loss_timeout,
            publish_clock=not args.no_clock_topic,
            platform_path=path,
        )
    except BackendError as err:  # no master
        print(f"uavland ros sim-node: error: {err}", file=sys.stderr)
        return EXIT_VEHICLE


def run_train(args) -> int:
    from uavland.backends.ros import training

    check_start_over(args)

    if (args.out is None) == (args.resume is None):
        raise ValueError("ros train needs exactly one of --out DIR (a new run) or --resume DIR")
    if args.resume is not None:
        check_resume_args(args)
        given = {k: v for k, v in (("namespace", args.namespace), ("clock", args.clock)) if v is not None}
        # ros.json's options, except those given again here
        options = backend_options(args.backend_options, **given)
        return training.resume(args.resume, args.episodes, options, start_over=args.start_over)
    options = backend_options(args.backend_options, namespace=args.namespace or "/mavros",
                              clock=args.clock or "realtime")  # fmt: skip
    return training.train(build_config(args), args.out, options)


def run_env(args) -> int:
    """Write mavros_msgs's Python modules and print the exports for ROS's tools (docs/ros.md)."""
    import shlex

    from uavland.backends.ros import mavros_msgs

    python_dir = mavros_msgs.write_python_package(args.python_dir.expanduser().resolve())
    for name, path in (("ROS_PACKAGE_PATH", mavros_msgs.PACKAGE_DIR.parent), ("PYTHONPATH", python_dir)):
        print(f"export {name}={shlex.quote(str(path))}${{{name}:+:${name}}}")
    return 0


def run_policy_node(args) -> int:
    from uavland.backends.ros import policy_node

    return policy_node.main(args)
