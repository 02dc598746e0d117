"""Domain randomisation: off by default, drawn per episode from the key, within its ranges."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from uavland.envs import functional
from uavland.struct import replace
from uavland.task import landing
from uavland.task import randomization as dr
from uavland.vehicle.iris import IrisParams

RESET = jax.jit(functional.reset)
STEP = jax.jit(functional.step)


def batch_reset(params, n, seed=0):
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    return jax.jit(jax.vmap(functional.reset, in_axes=(None, 0)))(params, keys)


ROBUST = functional.EnvParams(randomization=dr.ROBUST)


@pytest.fixture(scope="module")
def robust_batch():
    """400 randomised episodes: the states at reset, then (state, obs, info) after each of 10
    zero-action steps (one compiled batched step, as the fast training path runs it)."""
    states, _ = batch_reset(ROBUST, 400)
    step = jax.jit(jax.vmap(functional.step, in_axes=(None, 0, 0)))
    history, state = [], states
    for _ in range(10):
        state, obs, reward, _, _, info = step(ROBUST, state, jnp.zeros((400, 2)))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        history.append((state, obs, info))
    return states, history


def test_default_is_off_and_carries_no_conditions():
    params = functional.EnvParams()
    assert params.randomization == dr.OFF and not dr.OFF.enabled
    state, _ = RESET(params, jax.random.PRNGKey(0))
    assert state.conditions is None


def test_vehicle_is_drawn_per_episode_within_the_ranges(robust_batch):
    states, _ = robust_batch
    r, iris, nominal = dr.ROBUST, states.conditions.iris, IrisParams()
    for field, half in (("mass", r.mass), ("motor_constant", r.motor_constant),
                        ("time_constant_up", r.motor_time_constant),
                        ("rotor_drag_coefficient", r.rotor_drag)):  # fmt: skip
        ratio = np.asarray(getattr(iris, field)) / getattr(nominal, field)
        assert ratio.min() >= 1 - half - 1e-6 and ratio.max() <= 1 + half + 1e-6
        assert ratio.max() - ratio.min() > 1.5 * half  # spread over the range, not one value
    # Inertia scales with the mass; both motor time constants by one factor.
    ratio = np.asarray(iris.mass) / nominal.mass
    np.testing.assert_allclose(np.asarray(iris.inertia[0]) / nominal.inertia[0], ratio, rtol=1e-5)
    np.testing.assert_allclose(
        np.asarray(iris.time_constant_down) / nominal.time_constant_down,
        np.asarray(iris.time_constant_up) / nominal.time_constant_up, rtol=1e-5,
    )  # fmt: skip
    # The simulator starts each vehicle at its own hover speed.
    hover = jax.vmap(lambda i: i.hover_rotor_speed)(iris)
    np.testing.assert_allclose(states.sim.rotor_speeds[:, 0], hover, rtol=1e-5)


def test_same_key_same_episode_and_starts_unchanged():
    params = functional.EnvParams(randomization=dr.ROBUST)
    a, obs_a = RESET(params, jax.random.PRNGKey(7))
    b, obs_b = RESET(params, jax.random.PRNGKey(7))
    c, _ = RESET(params, jax.random.PRNGKey(8))
    assert jax.tree.all(jax.tree.map(lambda x, y: bool(jnp.all(x == y)), a, b))
    assert float(a.conditions.iris.mass) != float(c.conditions.iris.mass)
    # Randomisation does not move the default start: the same key gives the same start as off.
    _, obs_off = RESET(functional.EnvParams(), jax.random.PRNGKey(7))
    np.testing.assert_array_equal(obs_a, obs_off)


def test_observation_noise_is_in_what_the_agent_sees_not_in_the_reward(robust_batch):
    _, history = robust_batch
    state, obs, info = history[0]
    true = jax.vmap(lambda s: landing.observe(ROBUST.task, s.position, s.velocity))(state.sim)
    noise = np.asarray(obs - true)
    r = dr.ROBUST
    np.testing.assert_allclose(noise.std(axis=0), [r.position_noise] * 3 + [r.velocity_noise] * 3, rtol=0.15)
    np.testing.assert_allclose(state.obs, obs)  # the state keeps what the agent saw
    np.testing.assert_allclose(info["distance_to_center"], np.linalg.norm(true[:, :2], axis=1), rtol=1e-6)


def test_steady_wind_pushes_the_vehicle_and_gusts_have_their_spread(robust_batch):
    states, history = robust_batch
    wind = np.asarray(states.conditions.wind)
    assert np.all(np.linalg.norm(wind, axis=1) <= dr.ROBUST.wind_force) and np.all(wind[:, 2] == 0)
    drift = np.asarray(history[-1][0].sim.velocity[:, :2])
    strong = np.linalg.norm(wind, axis=1) > 1.0  # well above the 0.5 N gusts
    cosine = (
        np.sum(drift * wind[:, :2], axis=1) / np.linalg.norm(drift, axis=1) / np.linalg.norm(wind, axis=1)
    )
    assert np.mean(cosine[strong] > 0.5) > 0.9  # zero action: the vehicles drift downwind

    gusty = dr.Randomization(gust_force=0.5, gust_time=1.0)
    conditions = dr.sample_episode(gusty, IrisParams(), jax.random.PRNGKey(0))
    advance = jax.jit(lambda c: dr.advance(gusty, c, 0.1)[0])
    gusts = []
    for _ in range(3000):
        conditions = advance(conditions)
        gusts.append(np.asarray(conditions.gust))
    gusts = np.array(gusts)
    assert gusts[:, :2].std() == pytest.approx(0.5, rel=0.15)
    lag1 = np.corrcoef(gusts[:-1, 0], gusts[1:, 0])[0, 1]
    assert lag1 == pytest.approx(np.exp(-0.1), abs=0.05)  # correlation time 1 s at 10 Hz


def test_reset_to_needs_a_key_when_randomised():
    params = functional.EnvParams(randomization=dr.ROBUST)
    with pytest.raises(ValueError, match="pass key="):
        functional.reset_to(params, jnp.array([0.0, 0.0, 3.0]))
    state, _ = functional.reset_to(params, jnp.array([0.0, 0.0, 3.0]), jax.random.PRNGKey(0))
    assert state.conditions is not None


@pytest.mark.parametrize(
    "bad, match",
    [({"mass": -0.1}, "mass must be a finite number >= 0"), ({"rotor_drag": 1.0}, r"rotor_drag .* \[0, 1\)"),
     ({"gust_time": 0.0}, "gust_time must be > 0")],
)  # fmt: skip
def test_bad_ranges_are_rejected(bad, match):
    with pytest.raises(ValueError, match=match):
        dr.Randomization(**bad)


def test_options_from_names_and_dicts():
    assert dr.from_options(None) == dr.OFF
    assert dr.from_options("robust") == dr.ROBUST
    assert dr.from_options({"mass": 0.1}) == replace(dr.OFF, mass=0.1)
    with pytest.raises(KeyError, match="valid keys"):
        dr.from_options({"weight": 0.1})
    with pytest.raises(ValueError, match="valid"):
        dr.from_options("strong")
    assert all(getattr(dr.OFF, f.name) == 0 for f in dataclasses.fields(dr.OFF) if f.name != "gust_time")


def test_landing_env_takes_randomization():
    import gymnasium as gym

    import uavland  # noqa: F401

    env = gym.make("uavland/Landing-v0", randomization="robust")
    env.reset(seed=0)
    masses = {float(env.unwrapped._state.conditions.iris.mass)}
    env.reset()
    masses.add(float(env.unwrapped._state.conditions.iris.mass))
    assert len(masses) == 2
    with pytest.raises(ValueError, match="embedded simulator"):
        gym.make("uavland/Landing-v0", backend="mujoco", randomization="robust")
