"""uavland/MovingPlatform-v0 on MuJoCo (issue 13): the platform body follows its path, a vehicle
that lands on it is carried, and the task flown there agrees with the embedded simulator."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco is imported

import math  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")

from uavland import baselines, evaluation  # noqa: E402
from uavland.backends.mujoco.moving import MovingPlatformFleet  # noqa: E402
from uavland.envs import moving  # noqa: E402
from uavland.envs.moving_mujoco import evaluate_moving  # noqa: E402
from uavland.task import landing  # noqa: E402
from uavland.task import moving_platform as mp  # noqa: E402

pytestmark = pytest.mark.mujoco

TASK = landing.LandingParams()
TOP = np.array([0.0, 0.0, 0.05])  # the top centre above the platform body's origin (0.1 m box)


def test_the_platform_body_follows_its_path_at_and_between_control_steps():
    circle = mp.PlatformMotion("circle", speed=1.0, radius=3.0, heading=0.5, random_heading=False,
                               heave_amplitude=0.3, heave_period=4.0)  # fmt: skip
    line = mp.PlatformMotion("line", speed=1.5, heading=-2.0, random_heading=False)
    fleet = MovingPlatformFleet(2)
    origin = jnp.asarray(TASK.platform_center, jnp.float32)
    decks = [mp.start(m, TASK, jax.random.PRNGKey(0)) for m in (circle, line)]

    def start(decks):  # the fleet's (positions, velocities) of the decks
        return tuple(np.stack([np.asarray(getattr(d, f)) for d in decks]) for f in ("position", "velocity"))

    fleet.reset(np.array([[0.0, 0.0, 3.0], [5.0, 0.0, 3.0]]), platforms=start(decks))
    mid = []  # the circle's deck after each physics step of the last control step
    record = lambda f: mid.append(f.read_platforms(np.float64)[0][0])  # noqa: E731
    for k in range(30):
        decks = [mp.advance(m, TASK, d, 0.1) for m, d in zip((circle, line), decks, strict=True)]
        kw = {"on_substep": record} if k == 29 else {}
        fleet.step(np.zeros((2, 3)), platforms=start(decks), **kw)
        position, velocity = fleet.read_platforms(np.float64)
        np.testing.assert_allclose(position, start(decks)[0], atol=1e-6)
        np.testing.assert_allclose(velocity, start(decks)[1], atol=1e-6)
        np.testing.assert_allclose(fleet.platform_body_positions() + TOP, start(decks)[0], atol=1e-6)
    # After 3 s: the closed forms of the paths (the platform body moved 3 m x 1.5 on the line).
    for m, i in ((circle, 0), (line, 1)):
        expected, _ = mp.kinematics(m, origin, jnp.float32(m.heading), jnp.float32(3.0))
        np.testing.assert_allclose(fleet.platform_body_positions()[i] + TOP, expected, atol=1e-4)
    # Within the step: on the circle to well under a millimetre (the Hermite curve through the ends).
    times = 2.9 + 0.004 * np.arange(1, 26)
    exact = np.stack(
        [np.asarray(mp.kinematics(circle, origin, jnp.float32(0.5), jnp.float32(t))[0]) for t in times]
    )
    assert np.max(np.abs(np.stack(mid) - exact)) < 1e-4
    assert np.linalg.norm(np.stack(mid)[-1] - np.stack(mid)[0]) > 0.09  # it moved ~0.1 m within the step


def _land_and_ride(collision: bool):
    """The tracking baseline onto a 1 m/s line, then 2 s disarmed on the deck."""
    fleet = MovingPlatformFleet(1, platform_collision=collision)
    motion = mp.PlatformMotion("line", speed=1.0, heading=math.pi / 4, random_heading=False)
    return evaluate_moving(
        baselines.TrackingController(), fleet, np.array([[0.5, -0.5, 3.0]]), motion, record_trajectory=True,
        carry_steps=20,
    )  # fmt: skip


def test_a_vehicle_that_lands_on_the_moving_deck_is_carried():
    episodes, relative, decks = _land_and_ride(collision=True)
    assert bool(episodes.landed[0]) and bool(episodes.red_zone[0])
    n = int(episodes.length[0])
    carried = relative[n:, 0]  # relative to the deck, from touchdown on (the deck moving 2 m more)
    assert np.linalg.norm(decks[-1, 0, :2] - decks[n, 0, :2]) == pytest.approx(2.0, abs=0.01)
    assert np.max(np.abs(carried[:, :2] - carried[0, :2])) < 0.05  # stays where it touched down on it
    assert np.all(np.abs(carried[-5:, 3:]) < 0.05)  # at rest on the deck: the deck's velocity
    assert np.all(np.abs(carried[:, 2] - TASK.gear_height) < 0.02)  # standing on it, not fallen through


def test_trajectories_of_chunks_that_end_at_different_steps_line_up():
    """Two starts on a one-vehicle fleet are two chunks that end when their own episode does: the
    recorded flights come back side by side, the one that ended sooner held at its last row."""
    fleet = MovingPlatformFleet(1)
    motion = mp.PlatformMotion("line", speed=1.0, heading=0.0, random_heading=False)
    starts = np.array([[0.5, -0.5, 2.0], [2.0, 2.0, 4.0]])
    episodes, relative, decks = evaluate_moving(
        baselines.TrackingController(), fleet, starts, motion, record_trajectory=True
    )
    lengths = np.asarray(episodes.length)
    assert lengths[0] != lengths[1]  # the chunks ended at different steps
    assert relative.shape == (lengths.max() + 1, 2, 6) and decks.shape == (lengths.max() + 1, 2, 3)
    short = int(np.argmin(lengths))
    np.testing.assert_array_equal(
        relative[lengths[short] :, short],
        relative[lengths[short], short][None].repeat(lengths.max() - lengths[short] + 1, axis=0),
    )


def test_without_the_deck_colliding_the_vehicle_is_left_behind():
    # The same flight with the platform only drawn: the disarmed vehicle drops through it.
    episodes, relative, decks = _land_and_ride(collision=False)
    n = int(episodes.length[0])
    assert np.linalg.norm(relative[-1, 0, :2] - relative[n, 0, :2]) > 1.0
    assert relative[-1, 0, 2] < 0.0


@pytest.mark.slow  # 44 s under load ~11, most of it compiling the embedded rollouts
def test_the_task_on_mujoco_flies_the_embedded_platform_paths_and_measures():
    params = moving.EnvParams()
    starts = np.asarray(evaluation.default_starts(params, jax.random.PRNGKey(3), 4))
    fleet = MovingPlatformFleet(4)
    for policy in (baselines.TrackingController(), baselines.zero_action):
        on_mujoco = evaluate_moving(policy, fleet, starts)
        embedded = jax.tree.map(
            np.asarray, evaluation.rollout(policy, params, jnp.asarray(starts, jnp.float32))
        )
        np.testing.assert_array_equal(on_mujoco.landed, embedded.landed)
        np.testing.assert_array_equal(on_mujoco.red_zone, embedded.red_zone)
        np.testing.assert_array_equal(on_mujoco.length, embedded.length)
        landed = embedded.landed.astype(bool)  # beside the deck the gear meets the ground, not a spring:
        np.testing.assert_allclose(on_mujoco.distance_to_center[landed], embedded.distance_to_center[landed],
                                   atol=0.02)  # fmt: skip
        np.testing.assert_allclose(on_mujoco.distance_to_center, embedded.distance_to_center, atol=0.1)
    assert on_mujoco.landed.sum() < 4  # the zero action misses the moving deck


def _platform_centroid(frame: np.ndarray) -> np.ndarray:
    """Where the green deck is in a frame (fractions of width and height)."""
    green = (frame[..., 1] > 140) & (frame[..., 0] < 110) & (frame[..., 2] < 120)
    ys, xs = np.nonzero(green)
    return np.array([xs.mean() / frame.shape[1], ys.mean() / frame.shape[0]])


def test_render_on_the_moving_task_films_the_platform_moving(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v3 as iio

    from uavland.cli import main

    out = tmp_path / "moving.mp4"
    argv = ["render", "tracking", "--env", "uavland/MovingPlatform-v0", "--out", str(out), "--episodes", "1",
            "--width", "96", "--height", "64", "--fps", "10", "--view", "overview"]  # fmt: skip
    assert main.main(argv) == 0
    assert "1 landings, success 1.00, red zone 1.00" in capsys.readouterr().out
    frames = iio.imread(out)
    # 0.3 s held, ~3.3 s of flight, 1.5 s riding the deck, 0.6 s held, at 10 fps; the overview
    # camera stands still, so the deck's image moves only if the deck does (~4.8 m here).
    assert 45 <= len(frames) <= 75
    assert np.linalg.norm(_platform_centroid(frames[-1]) - _platform_centroid(frames[0])) > 0.1
    assert main.main(["render", "pd", "--out", str(tmp_path / "a.gif"), "--trajectory", "circle"]) == 2
    assert "--trajectory 'circle' needs --env uavland/MovingPlatform-v0" in capsys.readouterr().err


def test_the_gym_env_on_mujoco_counts_a_foot_on_the_deck_as_evaluate_moving_does():
    """On MuJoCo the moving deck is solid by default: a foot's contact is the touchdown, in the
    Gymnasium env as in ``evaluate_moving``, so one flight ends at the same step with the same
    measures either way. Before, from this start the env's episode ran its 40 steps with the
    vehicle standing on the deck, while evaluate_moving's touched down at step 25."""
    import gymnasium as gym

    start, motion = [2.2, -0.5, 2.0], mp.PlatformMotion("circle")
    env = gym.make("uavland/MovingPlatform-v0", backend="mujoco", platform={"trajectory": "circle"})
    assert env.unwrapped.backend.platform_collision
    obs, _ = env.reset(options={"start": start})
    policy, done, steps = baselines.TrackingController(), False, 0
    while not done:
        action = np.asarray(policy(obs, env.unwrapped.platform_velocity), np.float32)
        obs, _, terminated, truncated, info = env.step(action)
        steps, done = steps + 1, terminated or truncated
    fleet = MovingPlatformFleet(1)
    episodes = evaluate_moving(baselines.TrackingController(), fleet, np.array([start]), motion)
    assert info["touchdown"] and steps == int(episodes.length[0])
    assert info["touchdown_speed"] == pytest.approx(float(episodes.touchdown_speed[0]), abs=1e-5)
    assert info["distance_to_center"] == pytest.approx(float(episodes.distance_to_center[0]), abs=1e-5)


def test_the_gym_env_on_mujoco_flies_the_moving_deck_and_refuses_what_it_cannot():
    import gymnasium as gym

    from uavland.envs.moving_mujoco import MovingPlatformBackend

    start = {"start": [1.0, -2.0, 3.0]}
    on_mujoco = gym.make("uavland/MovingPlatform-v0", backend="mujoco", platform={"trajectory": "circle"})
    embedded = gym.make("uavland/MovingPlatform-v0", platform={"trajectory": "circle"})
    assert isinstance(on_mujoco.unwrapped.backend, MovingPlatformBackend)
    obs, _ = on_mujoco.reset(options=start)
    np.testing.assert_allclose(obs, embedded.reset(options=start)[0], atol=1e-6)  # the same deck
    policy, done, decks = baselines.TrackingController(), False, []
    while not done:
        action = np.asarray(policy(obs, on_mujoco.unwrapped.platform_velocity), np.float32)
        obs, _, terminated, truncated, info = on_mujoco.step(action)
        decks.append(on_mujoco.unwrapped.platform_position)
        done = terminated or truncated
    assert info["landed"] and info["red_zone"]
    assert np.linalg.norm(decks[-1][:2] - decks[0][:2]) > 2.5  # the circle's deck moved ~3 m
    with pytest.raises(ValueError, match="unknown backend 'gazebo'"):
        gym.make("uavland/MovingPlatform-v0", backend="gazebo")
    with pytest.raises(ValueError, match="read_platform"):
        gym.make("uavland/MovingPlatform-v0", backend=on_mujoco.unwrapped.backend.fleet)
