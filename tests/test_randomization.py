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


def test_default_is_off_and_carries_no_conditions():
    params = functional.EnvParams()
    assert params.randomization == dr.OFF and not dr.OFF.enabled
    state, _ = RESET(params, jax.random.PRNGKey(0))
    assert state.conditions is None


def test_vehicle_is_drawn_per_episode_within_the_ranges():
    r = dr.Randomization(mass=0.2, motor_constant=0.1, motor_time_constant=0.3, rotor_drag=0.5)
    states, _ = batch_reset(functional.EnvParams(randomization=r), 256)
    iris, nominal = states.conditions.iris, IrisParams()
    for field, half in (("mass", 0.2), ("motor_constant", 0.1), ("time_constant_up", 0.3),
                        ("rotor_drag_coefficient", 0.5)):  # fmt: skip
        ratio = np.asarray(getattr(iris, field)) / getattr(nominal, field)
        assert ratio.min() >= 1 - half - 1e-6 and ratio.max() <= 1 + half + 1e-6
        assert ratio.max() - ratio.min() > 1.5 * half  # spread over the range, not one value
    # Inertia scales with the mass; both motor time constants by one factor.
    np.testing.assert_allclose(
        np.asarray(iris.inertia[0]) / nominal.inertia[0], iris.mass / nominal.mass, rtol=1e-5
    )
    np.testing.assert_allclose(
        np.asarray(iris.time_constant_down) / nominal.time_constant_down,
        np.asarray(iris.time_constant_up) / nominal.time_constant_up, rtol=1e-5,
    )  # fmt: skip
    # The simulator starts each vehicle at its own hover speed.
    np.testing.assert_allclose(
        states.sim.rotor_speeds[:, 0], jax.vmap(lambda i: i.hover_rotor_speed)(iris), rtol=1e-5
    )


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


def test_observation_noise_is_in_what_the_agent_sees_not_in_the_reward():
    r = dr.Randomization(position_noise=0.05, velocity_noise=0.1)
    params = functional.EnvParams(randomization=r)
    states, _ = batch_reset(params, 500)
    step = jax.jit(jax.vmap(functional.step, in_axes=(None, 0, 0)))
    states, obs, _, _, _, info = step(params, states, jnp.zeros((500, 2)))
    true = jax.vmap(lambda s: landing.observe(params.task, s.position, s.velocity))(states.sim)
    noise = np.asarray(obs - true)
    np.testing.assert_allclose(noise.std(axis=0), [0.05] * 3 + [0.1] * 3, rtol=0.15)
    np.testing.assert_allclose(states.obs, obs)  # the state keeps what the agent saw
    np.testing.assert_allclose(info["distance_to_center"], np.linalg.norm(true[:, :2], axis=1), rtol=1e-6)


def test_steady_wind_pushes_the_vehicle_and_gusts_have_their_spread():
    wind_only = dr.Randomization(wind_force=1.5)
    params = functional.EnvParams(randomization=wind_only)
    state, _ = RESET(params, jax.random.PRNGKey(3))
    wind = np.asarray(state.conditions.wind)
    assert 0 < np.linalg.norm(wind) <= 1.5 and wind[2] == 0
    for _ in range(10):
        state, *_ = STEP(params, state, jnp.zeros(2))
    drift = np.asarray(state.sim.velocity[:2])
    assert drift @ wind[:2] > 0.5 * np.linalg.norm(drift) * np.linalg.norm(wind)  # downwind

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


def test_randomised_training_batch_compiles_and_flies():
    params = functional.EnvParams(randomization=dr.ROBUST)
    states, obs = batch_reset(params, 8)
    step = jax.jit(jax.vmap(functional.step, in_axes=(None, 0, 0)))
    for _ in range(5):
        states, obs, reward, *_ = step(params, states, jnp.zeros((8, 2)))
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))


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
