"""MuJoCo backend (the ``mujoco`` extra): the iris in MuJoCo under the embedded simulator's own
flight controller and motor model, the platform, the ground, and an offscreen renderer.

``LandingEnv(backend="mujoco")`` flies one vehicle; ``MujocoFleet`` many at once; docs/mujoco.md
describes the cross-check against the embedded simulator, transfer and videos."""

import os

# Offscreen rendering without a display (docs/mujoco.md, "Videos"); MuJoCo reads this on import.
os.environ.setdefault("MUJOCO_GL", "egl")

try:
    import mujoco  # noqa: F401
except ImportError as err:  # pragma: no cover - depends on the installation
    raise ImportError("the MuJoCo backend needs the mujoco extra: pip install 'uavland[mujoco]'") from err

from uavland.backends.mujoco.model import build_mjcf
from uavland.backends.mujoco.sim import MujocoBackend, MujocoFleet

__all__ = ["MujocoBackend", "MujocoFleet", "build_mjcf"]
