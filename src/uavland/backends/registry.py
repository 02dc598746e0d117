"""Named backends for ``LandingEnv(backend="...")``, imported only when asked for, so that a
missing optional dependency (MuJoCo, ROS) only matters to those who use it."""

from __future__ import annotations

import importlib

from uavland.backends.base import Backend

#: name -> "module:factory". The embedded simulator is the default and needs no entry.
BACKENDS: dict[str, str] = {
    "mavlink": "uavland.backends.mavlink.backend:MavlinkBackend",
    "mujoco": "uavland.backends.mujoco:MujocoBackend",
    "ros": "uavland.backends.ros.backend:RosBackend",
}


def make(name: str, **options) -> Backend:
    if name not in BACKENDS:
        valid = ["embedded", *sorted(BACKENDS)]
        raise ValueError(f"unknown backend {name!r}; valid backends: {valid}")
    module, factory = BACKENDS[name].split(":")
    return getattr(importlib.import_module(module), factory)(**options)
