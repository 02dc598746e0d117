"""uavland/MovingPlatform-v0 (issue 13): the platform's kinematics, the task in its frame, the
baselines, the shells; and the static task's numbers, which it must not change."""

from __future__ import annotations

import math

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uavland
from uavland import baselines, evaluation
from uavland.envs import functional, moving, tasks
from uavland.envs.gym_env import compiled_for_params
from uavland.task import landing
from uavland.task import moving_platform as mp

TASK = landing.LandingParams()
ORIGIN = jnp.asarray(TASK.platform_center, jnp.float32)


def fly_platform(motion: mp.PlatformMotion, seconds: float, key=None):
    """The platform after ``seconds`` of 0.1 s steps (the agent's rate), through ``advance``."""
    key = jax.random.PRNGKey(0) if key is None else key
    state = mp.start(motion, TASK, key)
    for _ in range(round(seconds / 0.1)):
        state = mp.advance(motion, TASK, state, 0.1)
    return state


# -- kinematics ---------------------------------------------------------------------------------


def test_line_moves_at_its_speed_along_its_heading():
    motion = mp.PlatformMotion("line", speed=1.2, heading=math.pi / 2, random_heading=False)
    state = fly_platform(motion, 2.5)
    np.testing.assert_allclose(state.position, [0.0, 3.0, 1.0], atol=1e-5)
    np.testing.assert_allclose(state.velocity, [0.0, 1.2, 0.0], atol=1e-6)


def test_circle_is_across_its_diameter_after_half_a_turn():
    speed, radius = 1.0, 3.0
    motion = mp.PlatformMotion("circle", speed=speed, radius=radius, heading=0.0, random_heading=False)
    state = fly_platform(motion, 3.0)  # a quarter turn is pi/2 * 3 s = 4.71 s: check a point on the way
    w = speed / radius
    np.testing.assert_allclose(
        state.position[:2], [radius * math.sin(3 * w), radius * (1 - math.cos(3 * w))], atol=1e-5
    )
    half = mp.kinematics(motion, ORIGIN, jnp.float32(0.0), jnp.float32(math.pi * radius / speed))
    np.testing.assert_allclose(half[0], [0.0, 2 * radius, 1.0], atol=1e-4)  # turning left
    np.testing.assert_allclose(half[1], [-speed, 0.0, 0.0], atol=1e-5)
    assert float(jnp.linalg.norm(state.velocity)) == pytest.approx(speed, rel=1e-5)


def test_figure_eight_is_fastest_at_the_crossing_and_reaches_its_half_width():
    speed, radius = 1.0, 3.0
    motion = mp.PlatformMotion("figure-eight", speed=speed, radius=radius, random_heading=False)
    w = speed / (radius * math.sqrt(2))
    quarter = mp.kinematics(motion, ORIGIN, jnp.float32(0.0), jnp.float32(math.pi / (2 * w)))
    np.testing.assert_allclose(quarter[0], [radius, 0.0, 1.0], atol=1e-4)  # the far end of a lobe
    np.testing.assert_allclose(quarter[1], [0.0, -radius * w, 0.0], atol=1e-5)
    period = mp.kinematics(motion, ORIGIN, jnp.float32(0.0), jnp.float32(2 * math.pi / w))
    np.testing.assert_allclose(period[0], ORIGIN, atol=1e-4)  # back at the crossing
    start = mp.start(motion, TASK, jax.random.PRNGKey(0))
    assert float(jnp.linalg.norm(start.velocity)) == pytest.approx(speed, rel=1e-5)


def test_random_drift_is_capped_integrated_and_seeded():
    motion = mp.PlatformMotion("random", speed=0.8, ou_std=2.0)  # std far above the cap: the cap bites
    a, b = fly_platform(motion, 4.0), fly_platform(motion, 4.0)
    np.testing.assert_array_equal(a.position, b.position)
    assert not np.array_equal(a.position, fly_platform(motion, 4.0, jax.random.PRNGKey(1)).position)
    state, path = mp.start(motion, TASK, jax.random.PRNGKey(0)), [0.0]
    for _ in range(40):
        new = mp.advance(motion, TASK, state, 0.1)
        speed = float(jnp.linalg.norm(new.velocity[:2]))
        assert speed <= 0.8 + 1e-5
        step = 0.5 * (state.velocity[:2] + new.velocity[:2]) * 0.1
        np.testing.assert_allclose(new.position[:2], state.position[:2] + step, atol=1e-5)
        path.append(speed)
        state = new
    assert max(path) == pytest.approx(0.8, rel=1e-4)
    assert float(state.position[2]) == pytest.approx(1.0)  # no heave asked


@pytest.mark.parametrize("trajectory", mp.TRAJECTORIES)
def test_heave_lifts_the_deck_by_its_amplitude_a_quarter_period_in(trajectory):
    motion = mp.PlatformMotion(trajectory, heave_amplitude=0.3, heave_period=4.0)
    state = fly_platform(motion, 1.0)
    assert float(state.position[2]) == pytest.approx(1.3, abs=1e-5)
    assert float(state.velocity[2]) == pytest.approx(0.0, abs=1e-5)


def test_bad_motion_names_the_field_and_the_valid_values():
    with pytest.raises(ValueError, match=r"trajectory must be one of \['line', 'circle'.*got 'zigzag'"):
        gym.make(uavland.MOVING_ENV_ID, platform={"trajectory": "zigzag"})
    with pytest.raises(ValueError, match=r"heave_amplitude must be a number in \[0, 0.9\], got 2"):
        gym.make(uavland.MOVING_ENV_ID, platform={"heave_amplitude": 2})
    with pytest.raises(KeyError, match=r"unknown platform key\(s\) \['sped'\]; valid keys"):
        gym.make(uavland.MOVING_ENV_ID, platform={"sped": 1.0})


# -- the task in the platform's frame --------------------------------------------------------------


def test_observation_is_relative_to_the_moving_top_centre():
    params = moving.EnvParams(motion=mp.PlatformMotion("line", speed=1.0, random_heading=False))
    state, obs = _reset_to(params, jnp.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(obs, [1.0, 2.0, 2.0, -1.0, 0.0, 0.0], atol=1e-6)
    for _ in range(5):
        state, obs, *_ = _step(params, state, jnp.zeros(2))
    world = np.asarray(state.sim.position)
    np.testing.assert_allclose(obs[:3], world - np.asarray(state.platform.position), atol=1e-5)
    np.testing.assert_allclose(obs[3:], np.asarray(state.sim.velocity) - [1.0, 0.0, 0.0], atol=1e-5)


# Compiled once per params (the simulator's must be constants), as the Gymnasium shells do.
_reset_to = compiled_for_params(moving.reset_to)
_step = compiled_for_params(moving.step)
_static_reset_to = compiled_for_params(functional.reset_to)
_static_step = compiled_for_params(functional.step)


def _episode(params, start, policy):
    state, obs = _reset_to(params, jnp.asarray(start, jnp.float32))
    for _ in range(params.task.max_steps):
        if getattr(policy, "uses_platform_velocity", False):
            action = policy(np.asarray(state.obs), np.asarray(state.platform.velocity))
        else:
            action = policy(np.asarray(state.obs))
        state, obs, reward, terminated, truncated, info = _step(
            params, state, jnp.asarray(action, jnp.float32)
        )
        if terminated or truncated:
            return state, bool(terminated), {k: float(v) for k, v in info.items()}
    raise AssertionError("the episode did not end within max_steps")


def test_touchdown_is_classified_on_the_moving_deck():
    # The platform drives 3 m along +x while the tracker lands on it: the touchdown is on red in
    # the platform's frame, where the platform no longer overlaps where it started.
    params = moving.EnvParams(motion=mp.PlatformMotion("line", speed=1.0, random_heading=False))
    state, terminated, info = _episode(params, [0.5, -0.5, 3.0], baselines.TrackingController())
    assert terminated and info["touchdown"] and info["landed"] and info["red_zone"]
    assert info["distance_to_center"] < TASK.red_half_size * math.sqrt(2)
    assert float(state.platform.position[0]) > 3.0  # it has moved on by more than 3 m
    assert float(state.sim.position[0]) > TASK.platform_half_size + 1.0  # beside where it started
    assert float(state.sim.position[2]) > TASK.platform_center[2]  # on the deck, 1 m up, not on the ground


def test_beside_the_deck_the_vehicle_falls_to_the_ground():
    params = moving.EnvParams(motion=mp.PlatformMotion("line", speed=0.0, random_heading=False))
    state, terminated, info = _episode(params, [3.5, 0.0, 1.5], baselines.zero_action)
    assert terminated and info["touchdown"] and not info["landed"] and not info["red_zone"]
    assert float(state.sim.position[2]) <= TASK.gear_height + 0.05  # down at the ground, not at 1 m
    # The static task ends the same flight at the deck's height beside it.
    static = functional.EnvParams()
    s, _ = _static_reset_to(static, jnp.array([3.5, 0.0, 1.5]))
    for _ in range(40):
        s, _, _, terminated, _, _ = _static_step(static, s, jnp.zeros(2))
        if terminated:
            break
    assert float(s.sim.position[2]) > 1.0


def test_a_deck_driving_into_a_low_vehicle_is_a_side_hit_not_a_landing():
    # Beside the deck, just below its top: the deck's edge (x = 2 m at t = 0) reaches x = 2.3 m in 0.3 s.
    params = moving.EnvParams(motion=mp.PlatformMotion("line", speed=1.0, random_heading=False))
    state, terminated, info = _episode(params, [2.3, 0.0, 1.05], baselines.zero_action)
    assert terminated and info["touchdown"] and not info["landed"]
    assert float(state.sim.position[2]) > TASK.gear_height + 0.2  # ended at the deck's side, not the ground


def test_still_platform_lands_as_the_static_task_does():
    # Speed 0, no heave: every landing on the deck is the static task's, to the bit.
    still = moving.EnvParams(motion=mp.PlatformMotion("line", speed=0.0))
    static = functional.EnvParams()
    starts = evaluation.default_starts(static, jax.random.PRNGKey(0), 64) * jnp.array([0.5, 0.5, 1.0])
    pd = baselines.PDLandingController()
    a, b = evaluation.rollout(pd, still, starts), evaluation.rollout(pd, static, starts)
    assert bool(jnp.all(b.landed))
    for field in ("episode_return", "length", "landed", "red_zone", "touchdown_speed", "distance_to_center"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


# -- baselines --------------------------------------------------------------------------------------


def test_zero_action_fails_while_the_tracking_baseline_lands():
    # The default platform (1 m/s in a straight line, any heading); the other paths: docs/moving.md.
    params = moving.EnvParams()
    starts = evaluation.default_starts(params, jax.random.PRNGKey(1), 100)
    zero = evaluation.summarize(evaluation.rollout(baselines.zero_action, params, starts))
    tracking = evaluation.summarize(evaluation.rollout(baselines.TrackingController(), params, starts))
    assert zero["success_rate"] < 0.3 and zero["red_zone_rate"] < 0.05
    assert tracking["success_rate"] == 1.0 and tracking["red_zone_rate"] >= 0.95


def test_tracking_baseline_is_the_pd_one_on_the_static_task():
    params = functional.EnvParams()
    starts = evaluation.default_starts(params, jax.random.PRNGKey(2), 32)
    a = evaluation.rollout(baselines.TrackingController(), params, starts)
    b = evaluation.rollout(baselines.PDLandingController(), params, starts)
    # The same flights; the returns to float32 rounding (XLA orders the feed-forward's sum its own way).
    for field in ("length", "landed", "red_zone"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    np.testing.assert_allclose(a.episode_return, b.episode_return, rtol=1e-6)


def test_static_task_numbers_are_unchanged():
    # docs/task.md's table (`uavland baselines --episodes 1000 --seed 0`), measured before the
    # moving platform existed; the static task must still give exactly these.
    params = functional.EnvParams()
    starts = evaluation.default_starts(params, jax.random.PRNGKey(0), 1000)
    zero = evaluation.summarize(evaluation.rollout(baselines.zero_action, params, starts))
    pd = evaluation.summarize(evaluation.rollout(baselines.PDLandingController(), params, starts))
    assert (zero["success_rate"], zero["red_zone_rate"]) == (0.492, 0.004)
    assert round(zero["mean_return"], 1) == 132.0 and round(zero["touchdown_speed"], 3) == 0.067
    assert (pd["success_rate"], pd["red_zone_rate"]) == (1.0, 1.0)
    assert round(pd["mean_return"], 1) == 483.2 and round(pd["distance_to_center"], 3) == 0.106


# -- the shells ------------------------------------------------------------------------------------


def test_check_env_is_clean():
    env = gym.make(uavland.MOVING_ENV_ID, platform={"trajectory": "random", "heave_amplitude": 0.2})
    check_env(env.unwrapped, skip_render_check=True)


def test_gym_env_lands_with_the_tracking_baseline_and_exposes_the_platform():
    env = gym.make(uavland.MOVING_ENV_ID, platform={"trajectory": "circle"})
    tracking = baselines.TrackingController()
    obs, _ = env.reset(seed=4)
    start = env.unwrapped.platform_position.copy()
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(
            tracking(obs, env.unwrapped.platform_velocity).astype(np.float32)
        )
        done = terminated or truncated
    assert terminated and info["landed"]
    assert set(info) == {"touchdown", "landed", "red_zone", "touchdown_speed", "distance_to_center"}
    assert np.linalg.norm(env.unwrapped.platform_position[:2] - start[:2]) > 2.0


def test_vector_env_steps_every_platform_and_resets_them():
    envs = gym.make_vec(uavland.MOVING_ENV_ID, num_envs=8)
    obs, _ = envs.reset(seed=0)
    np.testing.assert_allclose(
        np.linalg.norm(obs[:, 3:5], axis=1), 1.0, rtol=1e-5
    )  # hovering over a 1 m/s deck
    headings = np.arctan2(-obs[:, 4], -obs[:, 3])
    assert len(np.unique(np.round(headings, 3))) == 8  # each its own direction
    ended = np.zeros(8, bool)
    for _ in range(41):
        obs, reward, terminated, truncated, info = envs.step(np.zeros((8, 2), np.float32))
        ended |= terminated | truncated
    assert ended.all() and obs.shape == (8, 6)


def test_tasks_table_finds_each_tasks_functions():
    assert tasks.functional_module(uavland.ENV_ID) is functional
    assert tasks.module_for(moving.EnvParams()) is moving
    with pytest.raises(
        ValueError, match=r"env must be one of \['uavland/Landing-v0', 'uavland/MovingPlatform-v0'\]"
    ):
        tasks.functional_module("uavland/Landing-v9")


# -- learning (the CLI's train and eval paths) -----------------------------------------------------


# ~150 s on the shared 2-core machine (load ~3) when it compiles, 42-48 s with JAX's compilation
# cache warm (load ~2): training (~10 s of it), then 3 compiled evaluations per task
@pytest.mark.slow
def test_td3_learns_to_land_on_the_moving_deck(tmp_path):
    # 48 episodes of the measured configuration (docs/moving.md: TD3's defaults), as measured for
    # seed 0: its training evaluations land from 96-100 % of their starts from episode 40 to 120
    # (100 % at 24, 12 % at 32); at 48 the policy lands from 98 % of the 100 fresh starts on the
    # moving deck and 100 % on the static task (at 40: 99 % and 93 %); the zero action from 14 %.
    from uavland.agents import config as cfg
    from uavland.agents import run
    from uavland.agents.evaluate import evaluate_run

    config = cfg.from_dict({"algo": "td3", "episodes": 48, "seed": 0, "env": uavland.MOVING_ENV_ID})
    summary = run.train(config, tmp_path / "run", progress=False)
    assert summary["last_evaluation"]["success_rate"] >= 0.9
    assert cfg.to_dict(run.read_config(tmp_path / "run"))["env"] == uavland.MOVING_ENV_ID
    results = evaluate_run(tmp_path / "run", 100, 1)
    assert set(results) >= {"td3", "zero-action", "pd", "tracking"}
    assert results["td3"]["success_rate"] >= 0.9 > 0.3 > results["zero-action"]["success_rate"]
    on_static = evaluate_run(tmp_path / "run", 100, 1, env=uavland.ENV_ID)
    assert "tracking" not in on_static and on_static["td3"]["success_rate"] >= 0.8


def test_static_configs_keep_their_digest_and_bad_env_is_named():
    from uavland.agents import config as cfg

    assert "env" not in cfg.to_dict(cfg.default_config("td3"))  # older runs' config.json and digests hold
    with pytest.raises(
        ValueError, match=r"env must be one of \['uavland/Landing-v0', 'uavland/MovingPlatform-v0'\], got 'x'"
    ):
        cfg.default_config("td3", env="x")
