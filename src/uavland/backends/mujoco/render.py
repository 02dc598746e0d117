"""Videos of landings from MuJoCo's offscreen renderer: a chase camera, the platform, the path.

Headless: MuJoCo renders through EGL (``MUJOCO_GL=egl``, Mesa's software rasteriser where there
is no GPU: Debian's libegl1, libegl-mesa0, libopengl0 and libgl1-mesa-dri, which
``scripts/setup.sh`` installs) or OSMesa (``MUJOCO_GL=osmesa``, Debian's libosmesa6). Set
``MUJOCO_GL`` before ``mujoco`` is first imported; ``uavland render`` defaults it to ``egl``.

Frames are taken every few physics steps (real time at ``fps``), so a video shows the vehicle
tilting between the agent's 10 Hz decisions. ``uavland render`` writes them as MP4 or GIF.
How an episode is flown is ``render_landings``'s ``fly``, the task's harness, which the caller
gives (``uavland.transfer.film``: the static task; ``uavland.envs.moving_mujoco.film``: the moving
platform, which moves in the video and carries a landed vehicle on): this module knows the scene,
not the task.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import mujoco
import numpy as np

from uavland.backends.mujoco.sim import MujocoFleet

#: Seconds of the last frame held after each landing.
HOLD_SECONDS = 0.6
PATH_RGBA = np.array([0.1, 0.3, 1.0, 0.9], np.float32)
PATH_RADIUS = 0.015  # m
CAMERAS = ("chase", "overview")


def camera(fleet: MujocoFleet, kind: str = "chase") -> mujoco.MjvCamera:
    """``chase``: follows the vehicle from behind and above; ``overview``: the whole platform."""
    cam = mujoco.MjvCamera()
    if kind == "chase":
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = int(fleet.body_ids[0])
        cam.distance, cam.azimuth, cam.elevation = 4.5, 225.0, -25.0
    elif kind == "overview":
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = fleet.platform.center
        cam.distance, cam.azimuth, cam.elevation = 11.0, 225.0, -30.0
    else:
        raise ValueError(f"unknown camera {kind!r}; valid: {list(CAMERAS)}")
    return cam


def _draw_path(scene: mujoco.MjvScene, points: list[np.ndarray]) -> None:
    """The flown path as a chain of thin capsules added to the scene."""
    for a, b in zip(points[:-1], points[1:], strict=True):
        if scene.ngeom >= scene.maxgeom:
            return
        if np.linalg.norm(b - a) < 1e-6:
            continue
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), PATH_RGBA
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, PATH_RADIUS, a, b)
        scene.ngeom += 1


class FrameRecorder:
    """An ``on_substep`` callback (``MujocoFleet.step``'s) that renders every few physics steps."""

    def __init__(
        self,
        fleet: MujocoFleet,
        width: int = 640,
        height: int = 480,
        fps: int = 25,
        view: str = "chase",
        shadows: bool = False,
    ):
        if not 0 < fps <= 1 / fleet.sim.physics_dt:
            raise ValueError(f"fps must be in (0, {1 / fleet.sim.physics_dt:.0f}], got {fps}")
        self.every = round(1.0 / (fps * fleet.sim.physics_dt))  # physics steps per frame
        self.fleet, self.fps, self.shadows = fleet, fps, shadows
        self.renderer = mujoco.Renderer(fleet.model, height=height, width=width)
        self.camera = camera(fleet, view)
        self.frames: list[np.ndarray] = []
        self.path: list[np.ndarray] = []
        self._count = 0

    def new_episode(self) -> None:
        self.path, self._count = [], 0

    def __call__(self, fleet: MujocoFleet) -> None:
        self._count += 1
        if self._count % self.every:
            return
        self.path.append(fleet.data.xpos[fleet.body_ids[0]].copy())
        self.frames.append(self.render())

    def render(self) -> np.ndarray:
        self.renderer.update_scene(self.fleet.data, self.camera)
        # Shadows double the cost of a frame in Mesa's software rasteriser: off unless asked.
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        _draw_path(self.renderer.scene, self.path)
        return self.renderer.render().copy()

    def hold(self, seconds: float = HOLD_SECONDS, caption: str = "") -> None:
        """Repeat the current view (with a caption) for ``seconds``."""
        frame = _caption(self.render(), caption) if caption else self.render()
        self.frames += [frame] * max(1, round(seconds * self.fps))

    def close(self) -> None:
        self.renderer.close()


def _outcome(episode) -> str:
    if episode.red_zone[0]:
        return "red zone"
    if episode.landed[0]:
        return "on the platform"
    return "beside the platform" if episode.touchdown[0] else "no touchdown in time"


def _caption(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle([0, 0, image.width, 22], fill=(0, 0, 0))
    draw.text((8, 5), text, fill=(255, 255, 255))
    return np.asarray(image)


def render_landings(
    policy: Callable,
    starts,
    fleet: MujocoFleet | None = None,
    width: int = 640,
    height: int = 480,
    fps: int = 25,
    view: str = "chase",
    shadows: bool = False,
    *,
    fly: Callable,
):
    """Fly one evaluation episode of ``policy`` from each start on MuJoCo and film them one after
    another. Returns ``(frames, Episodes)``: RGB (height, width, 3) uint8 frames at ``fps``.
    ``fly(policy, fleet, start, on_substep)`` flies one episode of the task from a (1, 3) start
    and returns its ``Episodes`` (``uavland.transfer.film(task)``: the static task;
    ``uavland.envs.moving_mujoco.film(motion, task)``: the moving one)."""
    fleet = fleet or MujocoFleet(1)
    if fleet.n != 1:
        raise ValueError(f"render_landings films one vehicle at a time; got a fleet of {fleet.n}")
    recorder = FrameRecorder(fleet, width, height, fps, view, shadows)
    episodes = []
    try:
        for i, start in enumerate(np.asarray(starts, np.float64)):
            recorder.new_episode()
            fleet.reset(start[None])
            recorder.path.append(start.copy())
            recorder.hold(0.3)
            episode = fly(policy, fleet, start[None], recorder)
            episodes.append(episode)
            recorder.hold(caption=f"episode {i + 1}: {_outcome(episode)}, touchdown "
                                  f"{float(episode.touchdown_speed[0]):.2f} m/s, "
                                  f"{float(episode.distance_to_center[0]):.2f} m from centre")  # fmt: skip
    finally:
        recorder.close()
    return recorder.frames, jax.tree.map(lambda *x: np.concatenate(x), *episodes)
