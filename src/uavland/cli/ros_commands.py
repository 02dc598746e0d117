"""``uavland ros ...``: the ROS plug's commands (docs/ros.md).

- ``uavland ros sim-node``: the embedded simulator as a MAVROS-like ROS node.
- ``uavland ros policy-node POLICY``: fly a policy against any MAVROS vehicle, in a safety envelope.
"""

from __future__ import annotations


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
    sim.set_defaults(func=run_sim_node)

    pol = ros.add_parser(
        "policy-node", help="fly a trained policy (or the PD baseline) against a MAVROS vehicle"
    )
    pol.add_argument(
        "policy", help="a training run's directory (uavland.load_policy) or 'pd' for the PD baseline"
    )
    _common(pol)
    pol.add_argument(
        "--start",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        default=None,
        help="fly here first (task frame, m); default: the task's default start above the platform",
    )
    pol.add_argument(
        "--platform",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        default=None,
        help="platform top centre in the vehicle's local frame (default: the task's platform_center)",
    )
    pol.add_argument("--platform-param", default=None, help="ROS parameter holding the platform's [x, y, z]")
    pol.add_argument("--platform-topic", default=None, help="geometry_msgs/PoseStamped topic of the platform")
    pol.add_argument(
        "--fence",
        type=float,
        nargs=6,
        default=None,
        metavar=("XMIN", "XMAX", "YMIN", "YMAX", "ZMIN", "ZMAX"),
        help="geofence, task frame m (default: docs/ros.md, 'Safety envelope')",
    )
    pol.add_argument("--max-speed", type=float, default=None, help="m/s cap on commanded and measured speed")
    pol.add_argument("--stale-after", type=float, default=None, help="s: older state hands back to hover")
    pol.add_argument(
        "--on-touchdown",
        choices=["land", "hold"],
        default="land",
        help="after touchdown: switch to AUTO.LAND (default) or hold position",
    )
    pol.add_argument("--episodes", type=int, default=1, help="landings to fly (default 1)")
    pol.set_defaults(func=run_policy_node)


def _common(p) -> None:
    p.add_argument("--namespace", default="/mavros", help="MAVROS namespace (default /mavros)")
    p.add_argument(
        "--clock",
        choices=["realtime", "lockstep"],
        default="realtime",
        help="realtime (PX4 SITL, a drone) or lockstep (sim-node only; default realtime)",
    )


def run_sim_node(args) -> int:
    from uavland.ros import sim_node

    return sim_node.run(
        args.namespace,
        args.clock,
        args.spawn,
        args.rate,
        args.offboard_loss,
        args.offboard_loss_timeout,
        publish_clock=not args.no_clock_topic,
    )


def run_policy_node(args) -> int:
    from uavland.ros import policy_node

    return policy_node.main(args)
