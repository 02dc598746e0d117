"""The iris flown in MuJoCo by the embedded simulator's own flight controller and motor model.

At every physics step (``SimParams.physics_dt``, 4 ms) one compiled JAX call runs PX4's cascade
(``uavland.vehicle.px4.cascade``), the motor lag and the rotor wrench
(``uavland.vehicle.motors``) for every vehicle, from the state MuJoCo reports; the wrench goes
into ``MjData.xfrc_applied`` and ``mj_step`` advances the rigid bodies and contacts. The
controller's state and the rotor speeds live here, in the same types as the embedded simulator.

``MujocoFleet`` flies n vehicles in one MuJoCo world (they never touch each other): one JAX call
and one ``mj_step`` per physics step for all of them. ``MujocoBackend`` is one vehicle behind the
``uavland.backends.base.Backend`` interface.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax.flatten_util import ravel_pytree

from uavland.backends.base import Platform
from uavland.backends.embedded import SimParams
from uavland.backends.mujoco.model import build_mjcf, vehicle_name
from uavland.struct import replace
from uavland.vehicle import geometry, motors, px4
from uavland.vehicle.iris import IrisParams

#: Where the vehicles hover until the first ``reset``, world, m: 3 m up over the origin (the task's
#: default start height; a harness resets the fleet to its starts before flying it).
_PARKED = (0.0, 0.0, 3.0)


def _flat(tree) -> jnp.ndarray:
    return ravel_pytree(tree)[0]


@jax.jit
@jax.vmap
def _vehicle_rows(iris: IrisParams) -> jnp.ndarray:
    """Each vehicle's facts as one flat row."""
    return _flat(iris)


def _controller_and_motors(px4_params: px4.PX4Params, dt: float, iris, mixer, controller, rotor_speeds,
                           velocity_sp, state, armed, external_force):  # fmt: skip
    """One physics step of flight controller and motors for a batch of vehicles: the world-frame
    wrench [force, moment] on each body, the new controller state and rotor speeds. ``state`` is
    each vehicle's [quaternion, linear velocity (world), body rates] (n, 10)."""

    def one(iris, mixer, controller, rotor_speeds, velocity_sp, state, force):
        attitude, velocity, body_rates = state[:4], state[4:7], state[7:]
        commands, controller = px4.cascade(
            px4_params, iris, mixer, controller, velocity_sp, velocity, attitude, body_rates, dt, armed
        )
        rotor_speeds = motors.lag(iris, rotor_speeds, motors.speed_reference(iris, commands, armed), dt)
        body_velocity = geometry.rotate_inverse(attitude, velocity)
        rotor_force, rotor_moment = motors.wrench(iris, rotor_speeds, body_velocity, body_rates)
        wrench = jnp.concatenate(
            [geometry.rotate(attitude, rotor_force) + force, geometry.rotate(attitude, rotor_moment)]
        )
        return wrench, controller, rotor_speeds

    return jax.vmap(one)(iris, mixer, controller, rotor_speeds, velocity_sp, state, external_force)


class MujocoFleet:
    """n irises in one MuJoCo world, each under its own PX4 cascade; numpy (n, ...) in and out.

    Args:
        n: number of vehicles.
        sim: the embedded simulator's parameters (the iris, PX4 gains, physics and control step).
        platform: the platform's geometry (default ``Platform()``, the paper's); pass the task's
            (``LandingParams.platform``).
        gear_height: m, the body origin's height above the feet (default ``sim.iris.gear_height``);
            pass the task's (``LandingParams.gear_height``).
        platform_collision: the platform is a contact surface (default off, as in the paper).

    The fleet knows the scene's geometry, not the task: the harnesses that fly a task on it
    (``uavland.transfer``, ``uavland.envs.moving_mujoco``) take the task themselves and check that
    its platform and gear height are the fleet's.
    """

    #: The scene of uavland/MovingPlatform-v0 (``model.build_mjcf(moving=True)``): set by
    #: ``uavland.backends.mujoco.moving.MovingPlatformFleet``, which drives the platforms.
    moving = False

    def __init__(
        self,
        n: int = 1,
        sim: SimParams | None = None,
        platform: Platform | None = None,
        gear_height: float | None = None,
        platform_collision: bool = False,
    ):
        self.sim = sim or SimParams()
        self.n = n
        self.platform_collision = bool(platform_collision)
        self.control_dt = self.sim.control_dt
        #: The scene's geometry, plain (``model.build_mjcf``): the platform and the gear height.
        self.platform = platform or Platform()
        self.gear_height = float(self.sim.iris.gear_height if gear_height is None else gear_height)
        scene = build_mjcf(self.sim, self.platform, self.platform_collision, n_vehicles=n, moving=self.moving,
                           gear_height=self.gear_height)  # fmt: skip
        self.model = mujoco.MjModel.from_xml_string(scene)
        self.data = mujoco.MjData(self.model)
        self.body_ids = np.array([self.model.body(vehicle_name(i)).id for i in range(n)])
        joints = [self.model.joint(vehicle_name(i)) for i in range(n)]
        self._qpos = np.array([j.qposadr[0] for j in joints])[:, None] + np.arange(7)
        self._qvel = np.array([j.dofadr[0] for j in joints])[:, None] + np.arange(6)
        self._feet_of = {}  # geom id -> vehicle index (the feet are the vehicles' only colliders)
        for i in range(n):
            for k in range(len(self.sim.iris.rotor_positions)):
                self._feet_of[self.model.geom(f"{vehicle_name(i)}_foot{k}").id] = i
        self._platform_geom = self.model.geom("platform").id
        self._force = np.zeros(6)
        self._substep = self._compile_substep()
        # [quaternion, linear velocity, angular velocity] of each vehicle in (qpos, qvel) order.
        self._state_index = np.concatenate([self._qpos[:, 3:], self._qvel + self.model.nq], axis=1)
        self.set_vehicles([self.sim.iris] * n)
        self.reset(np.tile(_PARKED, (n, 1)))

    # -- vehicles ---------------------------------------------------------------------------
    def set_vehicles(self, irises: list[IrisParams]) -> None:
        """Fly these vehicles from now on (one ``IrisParams`` per vehicle; e.g. randomised ones):
        MuJoCo's masses and inertias follow (the mixers are the airframe's, PX4Params). Takes effect fully at
        the next ``reset`` (the rotor speeds start at each vehicle's hover speed there)."""
        if len(irises) != self.n:
            raise ValueError(f"need one IrisParams per vehicle ({self.n}), got {len(irises)}")
        self.irises = list(irises)
        for body, iris in zip(self.body_ids, irises, strict=True):
            self.model.body_mass[body] = float(iris.mass)
            self.model.body_inertia[body] = np.asarray(iris.inertia, np.float64)
        # MuJoCo derives constants from the masses (body_subtreemass, ...) once, at compilation:
        # without this a heavier vehicle flew 0.17 m off the embedded one's path in 3 s (mass x 1.1,
        # random commands), within 1e-5 m with it. It works on qpos0: keep the state around it.
        qpos, qvel, time = self.data.qpos.copy(), self.data.qvel.copy(), self.data.time
        mujoco.mj_setConst(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:], self.data.time = qpos, qvel, time
        mujoco.mj_forward(self.model, self.data)
        stacked = jax.tree.map(lambda *leaves: jnp.asarray(leaves, jnp.float32), *irises)
        self._iris = _vehicle_rows(stacked)
        self._mixer = jnp.broadcast_to(px4.mixer_matrix(self.sim.px4), (self.n, 4, 4))

    def _compile_substep(self):
        """The per-physics-step controller and motors, compiled, with the PX4 gains and the step
        as constants. Each vehicle's iris and its controller state (+ rotor speeds) travel as one
        flat float32 row: a JAX call costs per argument, and this one runs 250 times a second
        of flight."""
        px4_params, dt = self.sim.px4, self.sim.physics_dt
        zeros = jnp.zeros(3, jnp.float32)
        _, self._unravel_iris = ravel_pytree(jax.tree.map(jnp.float32, self.sim.iris))
        _, self._unravel_carry = ravel_pytree((px4.initial_state(zeros, zeros), jnp.zeros(4, jnp.float32)))

        def substep(iris, mixer, carry, velocity_sp, state, armed, external_force):
            controller, rotor_speeds = jax.vmap(self._unravel_carry)(carry)
            wrench, controller, rotor_speeds = _controller_and_motors(
                px4_params, dt, jax.vmap(self._unravel_iris)(iris), mixer, controller, rotor_speeds,
                velocity_sp, state, armed, external_force,
            )  # fmt: skip
            return wrench, jax.vmap(_flat)((controller, rotor_speeds))

        return jax.jit(substep)

    @property
    def controller(self) -> px4.ControllerState:
        """The vehicles' flight-controller states (batched ``ControllerState``)."""
        return jax.vmap(self._unravel_carry)(self._carry)[0]

    @property
    def rotor_speeds(self) -> np.ndarray:
        """Rotor speeds, rad/s, (n, 4)."""
        return np.asarray(jax.vmap(self._unravel_carry)(self._carry)[1])

    # -- Backend-like interface, batched ---------------------------------------------------
    def reset(self, positions, motors_running: bool = True, velocity_integral=None) -> None:
        """Every vehicle hovering level at its world position (n, 3), at rest, controllers reset
        (as ``embedded.hover_at``); ``motors_running=False`` starts with the rotors stopped.
        ``velocity_integral`` (n, 3) m/s^2, world, starts PX4's velocity integrators there instead
        of at zero (a vehicle that has hovered in a mean wind: ``uavland.task.realism.hover_trim``)."""
        positions = self._check(positions, "positions")
        mujoco.mj_resetData(self.model, self.data)
        qpos = np.concatenate([positions, np.tile([1.0, 0.0, 0.0, 0.0], (self.n, 1))], axis=1)
        self.data.qpos[self._qpos] = qpos
        mujoco.mj_forward(self.model, self.data)
        zeros = jnp.zeros((self.n, 3), jnp.float32)
        hover = np.array([iris.hover_rotor_speed for iris in self.irises], np.float32)
        rotor_speeds = jnp.asarray(np.repeat(hover[:, None], 4, axis=1) * float(motors_running))
        controller = jax.vmap(px4.initial_state)(zeros, zeros)
        if velocity_integral is not None:
            integral = jnp.asarray(self._check(velocity_integral, "velocity_integral"), jnp.float32)
            controller = replace(controller, velocity_integral=integral)
        self._carry = jax.vmap(_flat)((controller, rotor_speeds))
        self.time = 0.0
        #: Largest normal force between each vehicle's feet and the platform since reset, N.
        self.peak_platform_force = np.zeros(self.n)
        #: Whether each vehicle's feet touched the platform during the last ``step``.
        self.platform_contact = np.zeros(self.n, bool)

    def step(
        self,
        velocity_setpoints,
        armed: bool = True,
        external_force=None,
        on_substep: Callable[[MujocoFleet], None] | None = None,
        held_setpoints=None,
        hold_substeps=None,
    ) -> None:
        """Hold world-frame velocity setpoints (n, 3) for one control step. ``external_force``
        (n, 3) N in the world frame (wind) is held on the bodies; ``on_substep(self)`` is called
        after every physics step (e.g. to render frames between agent steps).
        ``held_setpoints`` (n, 3) are flown instead for each vehicle's first ``hold_substeps``
        (n,) physics steps: a setpoint that arrives late (``uavland.task.realism``; as
        ``embedded.control_step``'s ``held_setpoint``)."""
        setpoints = jnp.asarray(self._check(velocity_setpoints, "velocity_setpoints"), jnp.float32)
        held, hold = None, None
        if held_setpoints is not None:
            held = jnp.asarray(self._check(held_setpoints, "held_setpoints"), jnp.float32)
            hold = np.broadcast_to(np.asarray(hold_substeps if hold_substeps is not None else 0), (self.n,))
            if not np.all((hold >= 0) & (hold <= self.sim.substeps)):
                raise ValueError(f"hold_substeps must lie in [0, {self.sim.substeps}], got {hold_substeps!r}")
        force = jnp.zeros((self.n, 3), jnp.float32)
        if external_force is not None:
            force = jnp.asarray(self._check(external_force, "external_force"), jnp.float32)
        armed = jnp.float32(bool(armed))
        self.platform_contact = np.zeros(self.n, bool)
        for i in range(self.sim.substeps):
            state = np.concatenate([self.data.qpos, self.data.qvel])[self._state_index].astype(np.float32)
            flown = setpoints if held is None else jnp.where(jnp.asarray(i < hold)[:, None], held, setpoints)
            wrench, self._carry = self._substep(
                self._iris, self._mixer, self._carry, flown, state, armed, force
            )
            self.data.xfrc_applied[self.body_ids] = np.asarray(wrench, np.float64)
            mujoco.mj_step(self.model, self.data)
            self.time += self.sim.physics_dt
            if self.platform_collision:
                self._record_platform_contacts()
            if on_substep is not None:
                on_substep(self)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (m) and velocities (m/s) of the vehicles' bodies, world ENU, (n, 3) float32."""
        qpos, qvel = self.data.qpos[self._qpos], self.data.qvel[self._qvel]
        return qpos[:, :3].astype(np.float32), qvel[:, :3].astype(np.float32)

    def attitudes(self) -> np.ndarray:
        """Quaternions (w, x, y, z), body FLU -> world, (n, 4)."""
        return self.data.qpos[self._qpos][:, 3:].copy()

    def body_rates(self) -> np.ndarray:
        """Body-frame angular velocities, rad/s, (n, 3) (MuJoCo keeps a free joint's in the body
        frame, as the embedded simulator does)."""
        return self.data.qvel[self._qvel][:, 3:].copy()

    def close(self) -> None:
        pass

    # -- helpers ----------------------------------------------------------------------------
    def _check(self, values, name: str) -> np.ndarray:
        a = np.asarray(values, dtype=np.float64)
        if a.shape != (self.n, 3) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be a finite array of shape ({self.n}, 3), got {values!r}")
        return a

    def _record_platform_contacts(self) -> None:
        geoms = self.data.contact.geom[: self.data.ncon]
        for index in np.flatnonzero(np.any(geoms == self._platform_geom, axis=1)):
            other = int(geoms[index, 1] if geoms[index, 0] == self._platform_geom else geoms[index, 0])
            if other in self._feet_of:
                mujoco.mj_contactForce(self.model, self.data, int(index), self._force)
                i = self._feet_of[other]
                self.platform_contact[i] = True
                self.peak_platform_force[i] = max(self.peak_platform_force[i], abs(self._force[0]))


class OneVehicle:
    """What a backend of one vehicle on a one-vehicle fleet (``self.fleet``, a ``MujocoFleet``)
    answers from the fleet: ``MujocoBackend``'s and the moving task's
    (``uavland.envs.moving_mujoco.MovingPlatformBackend``)."""

    fleet: MujocoFleet

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        position, velocity = self.fleet.read()
        return position[0], velocity[0]

    @property
    def platform_collision(self) -> bool:
        """Whether the platform is solid: then a foot's contact with it is a touchdown (``Stepper``'s
        ``contact_touchdown``, as the fleet evaluators count it)."""
        return self.fleet.platform_collision

    @property
    def platform_contact(self) -> bool:
        """Whether a foot touched the platform during the last step."""
        return bool(self.fleet.platform_contact[0])

    def close(self) -> None:
        self.fleet.close()


class MujocoBackend(OneVehicle):
    """One iris in MuJoCo behind the ``Backend`` interface (``LandingEnv(backend="mujoco")``).

    Keyword options (``backend_options``): ``platform_collision`` (default False), ``sim``
    (``SimParams``), ``platform`` (a ``backends.base.Platform``) and ``gear_height`` (m): pass the
    env's task's (``task.platform``, ``task.gear_height``) when they are not the defaults."""

    def __init__(self, platform_collision: bool = False, sim: SimParams | None = None,
                 platform: Platform | None = None, gear_height: float | None = None):  # fmt: skip
        self.fleet = MujocoFleet(1, sim=sim, platform=platform, gear_height=gear_height,
                                 platform_collision=platform_collision)  # fmt: skip
        self.control_dt = self.fleet.control_dt

    def reset(self, position, motors_running: bool = True) -> None:
        self.fleet.reset(np.asarray(position, np.float64)[None], motors_running=motors_running)

    def step(self, velocity_setpoint, armed: bool = True, external_force=None) -> None:
        force = None if external_force is None else np.asarray(external_force)[None]
        self.fleet.step(np.asarray(velocity_setpoint)[None], armed=armed, external_force=force)

    @property
    def peak_platform_force(self) -> float:
        """Largest normal force of the platform on the feet since reset, N (the landing's impact;
        0 unless ``platform_collision``)."""
        return float(self.fleet.peak_platform_force[0])
