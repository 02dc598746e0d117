"""Motors and rotors of the iris, as gazebo_motor_model models them.

Each rotor speed follows its reference through a first-order lag with different time constants
up and down; thrust is ``k_f w^2``, the yaw reaction ``moment_constant * thrust`` opposes the spin,
and rotor drag opposes the hub's velocity across the rotor disc, proportional to ``|w|``.

Rotor quantities are a ``(4,)`` array or a tuple of four scalars (the simulator's component form,
``uavland.vehicle.geometry``); each function returns the kind it was given.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from uavland.vehicle import geometry
from uavland.vehicle.geometry import Vec3
from uavland.vehicle.iris import IrisParams


def speed_reference(iris: IrisParams, thrust_commands):
    """Rotor speed references (rad/s) for normalised per-rotor thrust commands in [0, 1].

    The square root makes thrust linear in the command, as PX4 assumes for its mixer
    (THR_MDL_FAC fitted to the motor curve)."""
    return jax.tree.map(lambda c: iris.max_rotor_speed * jnp.sqrt(jnp.clip(c, 0.0, 1.0)), thrust_commands)


def lag(iris: IrisParams, speed, reference, dt: float):
    """Advance the rotor speeds by dt through the first-order lag (exact discretisation)."""
    keep_up = jnp.exp(-dt / iris.time_constant_up)  # scalars: hoisted out of a batch
    keep_down = jnp.exp(-dt / iris.time_constant_down)
    return jax.tree.map(
        lambda w, ref: ref + (w - ref) * jnp.where(ref > w, keep_up, keep_down), speed, reference
    )


def wrench(iris: IrisParams, rotor_speeds, body_velocity, body_rates):
    """Total rotor force and moment on the body, both in the body frame."""
    rates = Vec3.of(body_rates)
    velocity = Vec3.of(body_velocity)
    forces, moments, reaction = [], [], []
    for i, (position, direction) in enumerate(zip(iris.rotor_positions, iris.rotor_directions, strict=True)):
        position = Vec3.of(position)
        speed = rotor_speeds[i]
        thrust = iris.motor_constant * speed**2
        hub_velocity = velocity + geometry.cross(rates, position)
        drag = -iris.rotor_drag_coefficient * jnp.abs(speed)  # times the velocity across the disc
        force = Vec3(drag * hub_velocity.x, drag * hub_velocity.y, thrust)
        forces.append(force)
        moments.append(geometry.cross(position, force))
        reaction.append(-direction * iris.moment_constant * thrust)  # a ccw rotor pushes the body cw
    moment = geometry.total(moments) + Vec3(0.0, 0.0, geometry.total(reaction))
    force = geometry.total(forces)
    return geometry.like(force, body_velocity), geometry.like(moment, body_velocity)
