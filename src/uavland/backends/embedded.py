"""The embedded simulator: the iris as a 6-DoF rigid body under its PX4 cascade, in pure JAX.

One ``control_step`` is one agent step (0.1 s): the velocity setpoint is held while the flight
controller, motors and rigid body advance ``control_dt / physics_dt`` substeps of 4 ms (Gazebo's
default world step). Everything is a pure function of ``(SimParams, SimState)``: ``jax.vmap`` it
for a batch of vehicles, ``jax.jit`` it inside a training loop.

The world has gravity and a flat ground at z = 0 (spring-damper contact with friction at the
landing gear, ``IrisParams.gear_height`` below the body origin); the
landing platform has no collision, as in the paper, so it is not part of the physics.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from uavland.backends.base import CONTROL_DT
from uavland.struct import pytree_dataclass
from uavland.vehicle import geometry, motors, px4
from uavland.vehicle.geometry import Quat, Vec3
from uavland.vehicle.iris import IrisParams
from uavland.vehicle.px4 import ControllerState, PX4Params

#: Ground contact: stiffness so the weight compresses it ~1 cm, critically damped, with viscous
#: friction and rotational damping while on the ground (the iris rests on its landing gear).
GROUND_STIFFNESS = 1500.0  # N/m
GROUND_DAMPING = 100.0  # N s/m
GROUND_FRICTION = 5.0  # N s/m
GROUND_ANGULAR_DAMPING = 0.5  # N m s/rad


@pytree_dataclass(static=("physics_dt", "control_dt"))
class SimParams:
    iris: IrisParams = IrisParams()
    px4: PX4Params = PX4Params()
    physics_dt: float = 0.004  # s, Gazebo's default max_step_size
    control_dt: float = CONTROL_DT  # s, the paper's 10 Hz agent rate

    @property
    def substeps(self) -> int:
        n = round(self.control_dt / self.physics_dt)
        if n < 1 or abs(n * self.physics_dt - self.control_dt) > 1e-9:
            raise ValueError(
                f"control_dt={self.control_dt} must be a whole multiple of physics_dt={self.physics_dt}"
            )
        return n


@pytree_dataclass
class SimState:
    """The vehicle's state. Fields are arrays at the interface; inside ``control_step``'s
    substep loop the same record holds ``geometry`` components (``components()``), which is
    what lets XLA fuse the batched loop (``uavland.vehicle.geometry``)."""

    position: jnp.ndarray  # (3,) m, world ENU, body origin
    velocity: jnp.ndarray  # (3,) m/s, world
    attitude: jnp.ndarray  # (4,) quaternion (w, x, y, z), body FLU -> world
    body_rates: jnp.ndarray  # (3,) rad/s, body frame
    rotor_speeds: jnp.ndarray  # (4,) rad/s
    controller: ControllerState
    time: jnp.ndarray  # () s of simulated time since reset

    def components(self) -> SimState:
        """This state with every vector as ``geometry`` components (what the substep loop carries)."""
        rotors = self.rotor_speeds
        if not isinstance(rotors, tuple):
            rotors = tuple(rotors[..., i] for i in range(rotors.shape[-1]))
        return SimState(
            Vec3.of(self.position), Vec3.of(self.velocity), Quat.of(self.attitude), Vec3.of(self.body_rates),
            rotors, self.controller.components(), self.time,
        )  # fmt: skip

    def arrays(self) -> SimState:
        """This state with every vector as an array (the interface form)."""
        rotors = self.rotor_speeds
        if isinstance(rotors, tuple):
            rotors = jnp.stack(rotors, axis=-1)
        return SimState(
            Vec3.of(self.position).array(), Vec3.of(self.velocity).array(), Quat.of(self.attitude).array(),
            Vec3.of(self.body_rates).array(), rotors, self.controller.arrays(), self.time,
        )  # fmt: skip


def hover_at(params: SimParams, position: jnp.ndarray) -> SimState:
    """A vehicle hovering level at ``position`` with zero velocity, rotors at hover speed."""
    zeros = jnp.zeros(3, dtype=jnp.float32)
    hover = params.iris.hover_rotor_speed * jnp.ones(4, dtype=jnp.float32)
    return SimState(
        position=jnp.asarray(position, dtype=jnp.float32),
        velocity=zeros,
        attitude=geometry.identity(),
        body_rates=zeros,
        rotor_speeds=hover,
        controller=px4.initial_state(zeros, zeros),
        time=jnp.zeros((), dtype=jnp.float32),
    )


def _ground_contact(
    iris: IrisParams, position: Vec3, velocity: Vec3, attitude: Quat, body_rates: Vec3
) -> tuple[Vec3, Vec3]:
    """Force (world) and moment (body) from the ground at z = 0, pushing at the landing gear:
    the feet, ``gear_height`` below the body origin along the body z axis."""
    body_z_up = 1.0 - 2.0 * (attitude.x**2 + attitude.y**2)  # world z of the body z axis
    depth = jnp.maximum(iris.gear_height * body_z_up - position.z, 0.0)
    in_contact = depth > 0.0
    normal = jnp.where(in_contact, GROUND_STIFFNESS * depth - GROUND_DAMPING * velocity.z, 0.0)
    normal = jnp.maximum(normal, 0.0)  # the ground pushes, never pulls
    friction = (jnp.where(in_contact, -GROUND_FRICTION * v, 0.0) for v in velocity[:2])
    moment = Vec3(*(jnp.where(in_contact, -GROUND_ANGULAR_DAMPING * w, 0.0) for w in body_rates))
    return Vec3(*friction, normal), moment


def physics_substep(
    params: SimParams,
    mixer: jnp.ndarray,
    state: SimState,
    velocity_sp: jnp.ndarray,
    armed: jnp.ndarray,
    external_force: jnp.ndarray,
) -> SimState:
    """One physics step: flight controller, motors, forces, rigid body (semi-implicit Euler).

    ``external_force`` (world frame, N) is any other force on the body, e.g. a wind gust.
    Takes and returns an array ``SimState`` or a component one (``SimState.components``)."""
    as_arrays = not isinstance(state.position, Vec3)
    state = state.components()
    iris, dt = params.iris, params.physics_dt
    commands, controller = px4.cascade(
        params.px4, iris, mixer, state.controller, Vec3.of(velocity_sp), state.velocity, state.attitude,
        state.body_rates, dt, armed,
    )  # fmt: skip
    rotor_speeds = motors.lag(iris, state.rotor_speeds, motors.speed_reference(iris, commands, armed), dt)
    body_velocity = geometry.rotate_inverse(state.attitude, state.velocity)
    rotor_force, rotor_moment = motors.wrench(iris, rotor_speeds, body_velocity, state.body_rates)
    ground_force, ground_moment = _ground_contact(
        iris, state.position, state.velocity, state.attitude, state.body_rates
    )

    force = geometry.rotate(state.attitude, rotor_force) + ground_force + Vec3.of(external_force)
    force = force + Vec3(0.0, 0.0, -iris.weight)
    velocity = state.velocity + force / iris.mass * dt
    inertia = Vec3.of(iris.inertia)
    moment = rotor_moment + ground_moment - geometry.cross(state.body_rates, inertia * state.body_rates)
    body_rates = state.body_rates + moment / inertia * dt

    new = SimState(
        position=state.position + velocity * dt,
        velocity=velocity,
        attitude=geometry.integrate(state.attitude, body_rates, dt),
        body_rates=body_rates,
        rotor_speeds=rotor_speeds,
        controller=controller,
        time=state.time + dt,
    )
    return new.arrays() if as_arrays else new


def control_step(
    params: SimParams,
    state: SimState,
    velocity_sp: jnp.ndarray,
    position_sp: jnp.ndarray | None = None,
    armed: bool | jnp.ndarray = True,
    external_force: jnp.ndarray | None = None,
    held_setpoint: jnp.ndarray | None = None,
    hold_substeps: int | jnp.ndarray = 0,
) -> SimState:
    """Hold a setpoint for one control step (``control_dt``) and advance the vehicle.

    ``velocity_sp`` is a world-frame velocity setpoint (m/s); with ``position_sp`` it is a
    feed-forward added to PX4's position P controller, re-evaluated at every physics step
    (PX4's offboard position mode). ``armed=False`` stops the motors. ``external_force``
    (world frame, N; default none) is held on the body for the whole step (wind).
    ``held_setpoint`` (default none) is flown instead of ``velocity_sp`` for the step's first
    ``hold_substeps`` physics steps: a setpoint that arrives late (``uavland.task.realism``)."""
    # The rotor geometry is static (PX4Params), so the mixer's pseudo-inverse is computed once
    # while tracing and becomes a constant, also where the other parameters are traced.
    with jax.ensure_compile_time_eval():
        mixer = px4.mixer_matrix(params.px4)
    velocity_sp = Vec3.of(jnp.asarray(velocity_sp, dtype=jnp.float32))
    armed = jnp.asarray(armed, dtype=jnp.float32)
    force = (
        Vec3(0.0, 0.0, 0.0) if external_force is None else Vec3.of(jnp.asarray(external_force, jnp.float32))
    )
    if position_sp is not None:
        position_sp = Vec3.of(jnp.asarray(position_sp, jnp.float32))

    if held_setpoint is not None:
        held_setpoint = Vec3.of(jnp.asarray(held_setpoint, jnp.float32))

    def substep(i, s: SimState) -> SimState:
        sp = velocity_sp
        if held_setpoint is not None:
            sp = Vec3(*(jnp.where(i < hold_substeps, h, v) for h, v in zip(held_setpoint, sp, strict=True)))
        if position_sp is not None:
            sp = sp + px4.position_control(params.px4, position_sp, s.position)
        return physics_substep(params, mixer, s, sp, armed, force)

    # The loop carries components, unpacked once per agent step (uavland.vehicle.geometry).
    return jax.lax.fori_loop(0, params.substeps, substep, state.components()).arrays()


class EmbeddedBackend:
    """The embedded simulator behind the ``Backend`` interface (one vehicle, numpy in and out).

    ``uavland.envs`` uses the fused functions of ``uavland.envs.functional`` for this simulator
    instead (one compiled call per agent step); this class is for code written against the
    generic interface, and is the reference the other backends are checked against."""

    def __init__(self, params: SimParams | None = None):
        self.params = params or SimParams()
        self.control_dt = self.params.control_dt
        self._step = jax.jit(control_step)
        self.state = hover_at(self.params, jnp.zeros(3))

    def reset(self, position) -> None:
        self.state = hover_at(self.params, jnp.asarray(position, dtype=jnp.float32))

    def step(self, velocity_setpoint) -> None:
        self.state = self._step(self.params, self.state, jnp.asarray(velocity_setpoint, jnp.float32))

    def read(self):
        position, velocity = jax.device_get((self.state.position, self.state.velocity))
        return np.asarray(position), np.asarray(velocity)

    def close(self) -> None:
        pass
