"""Motors and rotors of the iris, as gazebo_motor_model models them.

Each rotor speed follows its reference through a first-order lag with different time constants
up and down; thrust is ``k_f w^2``, the yaw reaction ``moment_constant * thrust`` opposes the spin,
and rotor drag opposes the hub's velocity across the rotor disc, proportional to ``|w|``.
"""

from __future__ import annotations

import jax.numpy as jnp

from uavland.vehicle import geometry

from uavland.vehicle.iris import IrisParams


def speed_reference(iris: IrisParams, thrust_commands: jnp.ndarray) -> jnp.ndarray:
    """Rotor speed references (rad/s) for normalised per-rotor thrust commands in [0, 1].

    The square root makes thrust linear in the command, as PX4 assumes for its mixer
    (THR_MDL_FAC fitted to the motor curve)."""
    return iris.max_rotor_speed * jnp.sqrt(jnp.clip(thrust_commands, 0.0, 1.0))


def lag(iris: IrisParams, speed: jnp.ndarray, reference: jnp.ndarray, dt: float) -> jnp.ndarray:
    """Advance the rotor speeds by dt through the first-order lag (exact discretisation)."""
    keep_up = jnp.exp(-dt / iris.time_constant_up)  # scalars: hoisted out of a batch
    keep_down = jnp.exp(-dt / iris.time_constant_down)
    return reference + (speed - reference) * jnp.where(reference > speed, keep_up, keep_down)


def wrench(
    iris: IrisParams, rotor_speeds: jnp.ndarray, body_velocity: jnp.ndarray, body_rates: jnp.ndarray
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Total rotor force and moment on the body, both in the body frame."""
    positions = jnp.asarray(iris.rotor_positions, dtype=jnp.float32)  # (4, 3)
    directions = jnp.asarray(iris.rotor_directions, dtype=jnp.float32)
    thrust = iris.motor_constant * rotor_speeds**2  # (4,)
    hub_velocity = body_velocity + jnp.cross(body_rates, positions)  # (4, 3)
    across_disc = hub_velocity * jnp.array([1.0, 1.0, 0.0], dtype=jnp.float32)
    drag = -iris.rotor_drag_coefficient * jnp.abs(rotor_speeds)[:, None] * across_disc
    forces = drag + thrust[:, None] * jnp.array([0.0, 0.0, 1.0], dtype=jnp.float32)
    reaction = -directions * iris.moment_constant * thrust  # a ccw rotor pushes the body cw
    moment = geometry.total(jnp.cross(positions, forces)) + jnp.array([0.0, 0.0, 1.0]) * geometry.total(reaction)
    return geometry.total(forces), moment

