"""The vehicle: PX4 iris facts, its motors and rotors, and the PX4 flight-controller cascade.

Everything here is a pure JAX function over small frozen dataclasses, shared by every backend
that simulates the vehicle (the embedded simulator and MuJoCo).
"""

from uavland.vehicle.iris import IrisParams
from uavland.vehicle.px4 import ControllerState, PX4Params

__all__ = ["IrisParams", "PX4Params", "ControllerState"]
