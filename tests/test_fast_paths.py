"""The fast paths compute what the plain ones do (docs/performance.md).

``control_step`` runs its substeps on components; ``physics_substep`` on arrays is the interface
other backends use; the Gymnasium shell compiles its step with the parameters as constants and
packs the results into one transfer. Each must agree with the plain path to float32 round-off.
"""

from __future__ import annotations

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import uavland
from uavland.backends import embedded
from uavland.envs import functional
from uavland.vehicle import px4

PARAMS = embedded.SimParams()


def test_control_step_equals_array_substeps():
    state = embedded.hover_at(PARAMS, jnp.array([0.5, -0.3, 2.0]))
    setpoint = jnp.array([1.5, -1.0, -0.5], jnp.float32)
    mixer = px4.mixer_matrix(PARAMS.px4)
    substep = jax.jit(embedded.physics_substep)
    by_arrays = state
    for _ in range(PARAMS.substeps):
        by_arrays = substep(PARAMS, mixer, by_arrays, setpoint, jnp.float32(1.0), jnp.zeros(3, jnp.float32))
    fused = jax.jit(embedded.control_step)(PARAMS, state, setpoint)
    for a, b in zip(jax.tree.leaves(fused), jax.tree.leaves(by_arrays), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-4)
    assert fused.position.shape == (3,) and fused.rotor_speeds.shape == (4,)


def test_gym_step_equals_functional_step():
    env = gym.make(uavland.ENV_ID)
    obs, _ = env.reset(options={"start": [1.0, -1.5, 3.0]})
    params = functional.EnvParams()
    state, reference_obs = functional.reset_to(params, jnp.array([1.0, -1.5, 3.0]))
    step = jax.jit(functional.step)  # parameters as an argument, results as separate arrays
    rng = np.random.default_rng(0)
    for _ in range(15):
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        state, reference_obs, ref_reward, ref_terminated, ref_truncated, ref_info = step(
            params, state, action
        )
        np.testing.assert_allclose(obs, reference_obs, rtol=1e-5, atol=1e-4)
        assert reward == pytest.approx(float(ref_reward), rel=1e-5, abs=1e-3)
        assert (terminated, truncated) == (bool(ref_terminated), bool(ref_truncated))
        assert sorted(info) == sorted(ref_info)
        for key, value in ref_info.items():
            assert type(info[key]) is (bool if value.dtype == bool else float)
            np.testing.assert_allclose(info[key], value, rtol=1e-5, atol=1e-4)
        assert obs.dtype == np.float32 and obs.shape == (6,)
        if terminated or truncated:
            break


def _primitives(jaxpr):
    for eqn in jaxpr.eqns:
        yield eqn.primitive.name
        for value in eqn.params.values():
            for sub in value if isinstance(value, (tuple, list)) else (value,):
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    yield from _primitives(inner)


def test_the_mixer_is_a_constant_where_the_parameters_are_traced():
    """The rotor geometry is static, so a step with its SimParams traced (``uavland eval``'s
    flights, a drawn vehicle) holds no pseudo-inverse: computed in the program, it had cost most
    of a rollout's compilation (docs/performance.md)."""
    state = embedded.hover_at(PARAMS, jnp.zeros(3))
    traced = jax.make_jaxpr(embedded.control_step)(PARAMS, state, jnp.zeros(3, jnp.float32))
    names = set(_primitives(traced.jaxpr))
    assert "scan" in names and "svd" not in names and "dot_general" not in names


def test_rotor_geometry_must_be_four_concrete_numbers():
    moved = px4.PX4Params(ca_rotor_px=np.array([0.2, -0.2, 0.2, -0.2]))
    assert moved.ca_rotor_px == (0.2, -0.2, 0.2, -0.2)
    # stored hashable, so jit takes it as a static part of the parameters
    np.testing.assert_allclose(jax.jit(px4.mixer_matrix)(moved), px4.mixer_matrix(moved), rtol=1e-6)
    with pytest.raises(ValueError, match=r"PX4Params.ca_rotor_km must be 4 numbers .* got \(0.05, 0.05\)"):
        px4.PX4Params(ca_rotor_km=(0.05, 0.05))
    with pytest.raises(ValueError, match="PX4Params.ca_rotor_py must be 4 numbers"):
        jax.jit(lambda y: px4.PX4Params(ca_rotor_py=y).ca_rotor_py)(jnp.zeros(4))
