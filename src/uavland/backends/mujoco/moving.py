"""The moving platform's scene on MuJoCo: one platform per vehicle, driven along a given path.

``MovingPlatformFleet`` is ``MujocoFleet`` in the moving scene (``model.build_mjcf(moving=True)``):
each vehicle has its own platform, a body on three slide joints whose position and velocity are
set at every physics step along the path the caller gives for each control step (the cubic
Hermite curve through the step's two ends, positions and velocities: exact at the ends for every
path of ``uavland.task.moving_platform``, smooth in between). The contacts then see the deck's
velocity, so friction carries a vehicle standing on it (a mocap body would not: MuJoCo gives
mocap bodies zero velocity in contacts, and a deck moved that way slides away under a vehicle).
The platforms collide by default: the moving task's deck is real (docs/moving.md).

The task flown on it (the platform's path, the deck's rules, the measures) is
``uavland.envs.moving_mujoco``'s: this module knows geometry, not the task.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from uavland.backends.base import Platform
from uavland.backends.embedded import SimParams
from uavland.backends.mujoco.model import platform_name
from uavland.backends.mujoco.sim import MujocoFleet


def hermite(p0, v0, p1, v1, s: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity at ``s`` in [0, h] on the cubic through (p0, v0) at 0 and (p1, v1)
    at ``h`` (numpy, broadcasting)."""
    t = s / h
    t2, t3 = t * t, t * t * t
    position = (
        (2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + t) * h * v0 + (3 * t2 - 2 * t3) * p1 + (t3 - t2) * h * v1
    )
    velocity = (6 * t2 - 6 * t) * (p0 - p1) / h + (3 * t2 - 4 * t + 1) * v0 + (3 * t2 - 2 * t) * v1
    return position, velocity


class MovingPlatformFleet(MujocoFleet):
    """n irises, each over its own driven platform (module docstring). As ``MujocoFleet``, with
    ``platforms=(positions, velocities)`` ((n, 3) each: the platforms' top centres, world) at
    ``reset`` (where they start; default at ``platform.center``, still) and at ``step``
    (where they are at the step's end; default: they stand still)."""

    moving = True

    def __init__(
        self,
        n: int = 1,
        sim: SimParams | None = None,
        platform: Platform | None = None,
        gear_height: float | None = None,
        platform_collision: bool = True,
    ):
        super().__init__(
            n, sim=sim, platform=platform, gear_height=gear_height, platform_collision=platform_collision
        )
        names = [platform_name(i) for i in range(n)]
        self._platform_geoms = np.array([self.model.geom(name).id for name in names])
        self._platform_bodies = np.array([self.model.body(name).id for name in names])
        slides = [[self.model.joint(f"{name}_{axis}") for axis in "xyz"] for name in names]
        self._platform_qpos = np.array([[j.qposadr[0] for j in row] for row in slides])
        self._platform_qvel = np.array([[j.dofadr[0] for j in row] for row in slides])
        self._origin = np.asarray(self.platform.center, np.float64)
        self._is_platform = np.zeros(self.model.ngeom, bool)  # geom id -> is a platform
        self._is_platform[self._platform_geoms] = True
        self._qpos_flat, self._qvel_flat = self._platform_qpos.ravel(), self._platform_qvel.ravel()
        # The Hermite curve's weights of (p0, h v0, p1, h v1) and their rates at each physics step's
        # end within a control step (one matrix product per control step drives all substeps).
        h, dt = self.control_dt, self.sim.physics_dt
        t = np.minimum(np.arange(1, self.sim.substeps + 1) * dt, h)[:, None] / h
        self._weights = np.hstack(
            [2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, 3 * t**2 - 2 * t**3, t**3 - t**2]
        )
        self._rates = (
            np.hstack([6 * t**2 - 6 * t, 3 * t**2 - 4 * t + 1, 6 * t - 6 * t**2, 3 * t**2 - 2 * t]) / h
        )

    def reset(self, positions, motors_running: bool = True, platforms=None, **options) -> None:
        super().reset(positions, motors_running=motors_running, **options)
        if platforms is not None:
            self._set_platforms(*(self._check(x, "platforms") for x in platforms))
            mujoco.mj_forward(self.model, self.data)

    def step(
        self,
        velocity_setpoints,
        armed: bool = True,
        external_force=None,
        on_substep: Callable[[MujocoFleet], None] | None = None,
        platforms=None,
        **options,
    ) -> None:
        here, velocity = self.read_platforms(np.float64)
        if platforms is None:
            end = (here, np.zeros_like(here))
        else:
            end = tuple(self._check(x, "platforms") for x in platforms)
        h = self.control_dt
        ends = np.stack([here, h * velocity, end[0], h * end[1]]).reshape(4, -1)  # (4, n * 3)
        qpos = self._weights @ ends - np.tile(self._origin, self.n)  # (substeps, n * 3): hermite()'s
        qvel = self._rates @ ends
        count = [0]

        def drive(fleet: MujocoFleet) -> None:  # after each physics step: the deck where it is next
            k = min(count[0], len(qpos) - 1)
            count[0] += 1
            self.data.qpos[self._qpos_flat], self.data.qvel[self._qvel_flat] = qpos[k], qvel[k]
            if on_substep is not None:
                on_substep(fleet)

        super().step(
            velocity_setpoints, armed=armed, external_force=external_force, on_substep=drive, **options
        )
        self._set_platforms(*end)  # exactly where the path is at the step's end
        mujoco.mj_kinematics(self.model, self.data)

    def read_platforms(self, dtype=np.float32) -> tuple[np.ndarray, np.ndarray]:
        """World positions (m) and velocities (m/s) of the platforms' top centres, as MuJoCo has
        them (the slide joints' state), (n, 3)."""
        position = self._origin + self.data.qpos[self._platform_qpos]
        return position.astype(dtype), self.data.qvel[self._platform_qvel].astype(dtype)

    def platform_body_positions(self) -> np.ndarray:
        """World positions of the platforms' bodies (the boxes' centres, 0.05 m below the top) from
        MuJoCo's kinematics, (n, 3)."""
        return self.data.xpos[self._platform_bodies].copy()

    def _set_platforms(self, positions, velocities) -> None:
        self.data.qpos[self._platform_qpos] = positions - self._origin
        self.data.qvel[self._platform_qvel] = velocities

    def _record_platform_contacts(self) -> None:  # every platform, not the first one only
        geoms = self.data.contact.geom[: self.data.ncon]
        is_platform = self._is_platform[geoms]
        for index in np.flatnonzero(np.any(is_platform, axis=1)):
            other = int(geoms[index, 1] if is_platform[index, 0] else geoms[index, 0])
            if other in self._feet_of:
                mujoco.mj_contactForce(self.model, self.data, int(index), self._force)
                i = self._feet_of[other]
                self.platform_contact[i] = True
                self.peak_platform_force[i] = max(self.peak_platform_force[i], abs(self._force[0]))
