"""``uavland/MovingPlatform-v0``: the moving-platform task as a Gymnasium env and vector env.

The static task's shells (``LandingEnv``, ``LandingVectorEnv``) with the moving task's params:
they call the pure functions of the task their params belong to (``uavland.envs.tasks``), so
every step here is one compiled call of ``uavland.envs.moving.step`` (vmapped in the vector env).

On another backend the shell drives one ``uavland.task.moving_stepping.MovingStepper``: the
backend holds the vehicle and reports the platform (``read_platform``). ``backend="mujoco"``
builds ``uavland.envs.moving_mujoco.MovingPlatformBackend`` (MuJoCo drives the deck along
``platform``, colliding); ``backend="ros"`` builds ``uavland.backends.ros.moving.MovingPlatformRosBackend``
(the deck's pose from ``backend_options["platform_topic"]``); ``backend="mavlink"``
``uavland.backends.mavlink.moving.MovingPlatformMavlinkBackend`` (the deck's pose in
LANDING_TARGET); a ``Backend`` instance must have ``read_platform``.

``platform`` sets how the platform moves: a ``PlatformMotion`` or a dict of its fields, e.g.
``gymnasium.make("uavland/MovingPlatform-v0", platform={"trajectory": "circle", "speed": 0.5})``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavland.backends.base import Backend
from uavland.envs import moving
from uavland.envs.gym_env import LandingEnv, task_params
from uavland.envs.vector import LandingVectorEnv
from uavland.struct import from_mapping
from uavland.task import landing, moving_stepping
from uavland.task import moving_platform as mp
from uavland.task import randomization as dr


def platform_motion(
    platform: mp.PlatformMotion | dict | None, task: landing.LandingParams
) -> mp.PlatformMotion:
    """The platform's motion from a ``PlatformMotion`` or a dict of its fields (checked)."""
    if not isinstance(platform, mp.PlatformMotion):
        platform = from_mapping(mp.PlatformMotion, dict(platform or {}), "platform")
    return mp.check_motion(platform, task)


def env_params(
    task: landing.LandingParams, randomization: dr.Randomization, platform: mp.PlatformMotion | dict | None
) -> moving.EnvParams:
    return moving.EnvParams(task=task, randomization=randomization, motion=platform_motion(platform, task))


class MovingPlatformEnv(LandingEnv):
    """Land the iris on a moving platform (docs/moving.md). ``task`` and keyword options as for
    ``LandingEnv``; ``platform`` as in the module docstring."""

    def __init__(
        self,
        render_mode: str | None = None,
        task: landing.LandingParams | dict | None = None,
        platform: mp.PlatformMotion | dict | None = None,
        randomization: dr.Randomization | dict | str | None = None,
        backend: str | Backend = "embedded",
        backend_options: dict | None = None,
        **task_options: Any,
    ):
        checked = task_params(task, task_options)
        motion = platform_motion(platform, checked)
        vehicle = _moving_backend(backend, dict(backend_options or {}), checked, motion)
        try:
            super().__init__(
                vehicle or "embedded", render_mode=render_mode, task=checked, randomization=randomization
            )
        except BaseException:
            if vehicle is not None:
                vehicle.close()
            raise
        self.params = env_params(self.params.task, self.params.randomization, motion)
        if self.backend is not None:  # the moving task's step on the backend (module docstring)
            self._stepper = moving_stepping.MovingStepper(self.task, self.backend)

    @property
    def platform_position(self) -> np.ndarray:
        """World position (m) of the platform's top centre now."""
        self._require_state()
        if self.backend is not None:
            return np.asarray(self.backend.read_platform()[0])
        return np.asarray(self._state.platform.position)

    @property
    def platform_velocity(self) -> np.ndarray:
        """World velocity (m/s) of the platform now (what ``baselines.TrackingController`` feeds forward)."""
        self._require_state()
        if self.backend is not None:
            return np.asarray(self.backend.read_platform()[1])
        return np.asarray(self._state.platform.velocity)

    def _require_state(self) -> None:
        if self._state is None:
            raise RuntimeError("call reset() before reading the platform")


def _moving_backend(backend, options: dict, task: landing.LandingParams, motion: mp.PlatformMotion):
    """The backend of the moving task (module docstring), or None for the embedded simulator."""
    if isinstance(backend, Backend):
        if options:
            raise KeyError(f"backend_options are for a named backend, not an instance: {sorted(options)}")
        if not moving_stepping.has_platform(backend):
            raise ValueError(f"uavland/MovingPlatform-v0 needs a backend with read_platform(); "
                             f"{type(backend).__name__} has none")  # fmt: skip
        return backend
    if backend == "embedded":
        if options:
            raise KeyError(f"the embedded backend takes no backend_options, got {sorted(options)}")
        return None
    if backend == "mujoco":
        from uavland.envs.moving_mujoco import MovingPlatformBackend

        if "motion" in options:
            raise KeyError("the platform's motion is the env's platform=..., not a backend option")
        return MovingPlatformBackend(motion=motion, **{"task": task, **options})
    if backend == "ros":
        from uavland.backends.ros.moving import MovingPlatformRosBackend

        return MovingPlatformRosBackend(**{"platform_center": task.platform_center, **options})
    if backend == "mavlink":
        from uavland.backends.mavlink.moving import MovingPlatformMavlinkBackend

        return MovingPlatformMavlinkBackend(**{"platform_center": task.platform_center, **options})
    raise ValueError(f"unknown backend {backend!r}; valid backends: ['embedded', 'mavlink', 'mujoco', 'ros']")


class MovingPlatformVectorEnv(LandingVectorEnv):
    """``gymnasium.make_vec("uavland/MovingPlatform-v0", num_envs=N)``: N vehicles, each over its
    own moving platform, in one batched call (autoreset as ``LandingVectorEnv``)."""

    def __init__(
        self,
        num_envs: int = 1,
        task: landing.LandingParams | dict | None = None,
        max_episode_steps: int | None = None,
        randomization: dr.Randomization | dict | str | None = None,
        render_mode: str | None = None,
        platform: mp.PlatformMotion | dict | None = None,
        **task_options,
    ):
        super().__init__(
            num_envs, task=task, max_episode_steps=max_episode_steps, randomization=randomization,
            render_mode=render_mode, **task_options,
        )  # fmt: skip
        self.params = env_params(self.params.task, self.params.randomization, platform)

    @property
    def platform_velocity(self) -> np.ndarray:
        """(num_envs, 3) world velocities (m/s) of the platforms now."""
        if self._states is None:
            raise RuntimeError("call reset() before reading the platforms")
        return np.asarray(self._states.platform.velocity)
