"""``uavland mavlink policy-node POLICY``: fly a policy against any PX4 over MAVLink, no ROS.

The same flight as ``uavland ros policy-node`` (``uavland.backends.ros.policy_node.fly_episode``: fly to
the start on the envelope's leg, then the policy at 10 Hz) inside the same safety envelope
(``uavland.safety``: geofence, speed cap, stale-state hand-back, pilot override), with
``MavlinkBackend`` as the vehicle. Nothing of either is copied here: this module only opens the
MAVLink vehicle and runs the episodes. Exit codes as the ROS node's: 0 every episode touched
down on the platform, 1 one did not, 3 the envelope handed back, 4 the vehicle could not be
flown, 130 Ctrl-C; every exit hands the vehicle back to a confirmed Hold unless it is landing or
disarmed.
"""

from __future__ import annotations

from uavland.backends.ros.policy_node import STATE_TIMEOUT, run
from uavland.safety import SafetyEnvelope


def main(args, log=print) -> int:
    """``uavland mavlink policy-node`` (arguments: ``uavland.cli.mavlink_commands``)."""
    from uavland.backends.mavlink.backend import MavlinkBackend

    def open_backend(envelope: SafetyEnvelope) -> MavlinkBackend:
        # A silent vehicle is handed back within STATE_TIMEOUT s even mid-step, and before each step
        # as soon as its last position is stale_after old.
        return MavlinkBackend(url=args.url, platform=args.platform, timeout=STATE_TIMEOUT,
                              stale_after=envelope.stale_after)  # fmt: skip

    return run(args, open_backend, "uavland mavlink policy-node", log)
