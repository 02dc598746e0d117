"""Realism (issue 10): the estimate's statistics, the latencies, the Dryden spectrum, "off"
unchanged, the Gymnasium checker with every preset, presets mixed in one batch."""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uavland  # noqa: F401 - registers the env
from uavland.agents.config import TrainConfig
from uavland.envs import functional
from uavland.struct import replace
from uavland.task import landing
from uavland.task import realism as rl

HOVER = landing.LandingParams(descent_gain=0.0)  # the vehicle holds its height: latency tests
IRIS = functional.EnvParams().sim.iris


def _lag1(x: np.ndarray) -> float:
    d = x - x.mean(axis=0)
    return float(np.sum(d[1:] * d[:-1]) / np.sum(d * d))


def test_estimate_error_has_the_stated_mean_std_and_autocorrelation():
    """Over 4096 vehicles x 200 steps of 0.1 s, the estimate's error: mean ~0, std
    sqrt(sigma_b^2 + sigma_w^2), lag-1 autocorrelation exp(-dt/tau) sigma_b^2 / std^2 (per axis),
    for SITL's bias-only errors and for a preset with a white part."""
    dt = 0.1
    with_white = replace(
        rl.SITL, position_white_std=(0.01, 0.01, 0.02), velocity_white_std=(0.02, 0.02, 0.03)
    )
    for r in (rl.SITL, with_white):
        obs = jnp.zeros(6, jnp.float32)

        def episode(key, r=r, obs=obs):
            state, first = rl.sample(r, IRIS, obs, key)

            def body(s, _):
                s, seen = rl.observe(r, s, obs, dt)
                return s, seen

            _, seen = jax.lax.scan(body, state, None, length=200)
            return jnp.concatenate([first[None], seen])

        errors = np.asarray(jax.jit(jax.vmap(episode))(jax.random.split(jax.random.PRNGKey(0), 4096)))
        bias = np.concatenate([r.position_bias_std, r.velocity_bias_std])
        white = np.concatenate([r.position_white_std, r.velocity_white_std])
        tau = np.concatenate([r.position_bias_time, r.velocity_bias_time])
        std = np.sqrt(bias**2 + white**2)
        lag1 = np.exp(-dt / tau) * bias**2 / std**2
        e = errors.reshape(-1, 6)  # every (vehicle, step)
        np.testing.assert_array_less(np.abs(e.mean(axis=0)), 0.05 * std)
        np.testing.assert_allclose(e.std(axis=0), std, rtol=0.03)
        measured = [np.mean([_lag1(errors[v, :, i]) for v in range(0, 4096, 16)]) for i in range(6)]
        # Lag-1 of a 201-sample series is biased low by ~(1 + 4 r) / n; the tolerance covers it.
        np.testing.assert_allclose(measured, lag1, atol=0.04)


@functools.partial(jax.jit, static_argnums=0)
def _flight(task, r, actions, key):
    """The agent's observations and the true states of one flight, from a hover at (0, 0, 3);
    ``r`` is traced, so one compilation serves every preset (None compiles its own)."""
    params = functional.EnvParams(task=task, realism=r)
    state, obs = functional.reset_to(params, jnp.array([0.0, 0.0, 3.0]), key)

    def body(s, a):
        s, obs, *_ = functional.step(params, s, a)
        return s, (obs, landing.observe(task, s.sim.position, s.sim.velocity))

    return jax.lax.scan(body, state, actions)[1]


def _fly(r, actions, task=HOVER):
    if r is not None:
        r = jax.tree.map(lambda v: jnp.asarray(v, jnp.float32), r)
    seen, true = _flight(task, r, actions, jax.random.PRNGKey(0))
    return np.asarray(seen), np.asarray(true)


def test_latency_delays_the_response_by_the_stated_steps():
    """A velocity step at step 0: with setpoint latency 2 the vehicle's trajectory is the
    undelayed one 2 steps later; with observation latency 3 the agent sees at step k the true
    state of step k - 3; a fractional setpoint latency lies between its neighbours."""
    actions = jnp.tile(jnp.array([[0.5, 0.0]], jnp.float32), (20, 1))
    quiet = rl.OFF  # no error, no wind: only the latencies act
    _, true0 = _fly(quiet, actions)
    _, true2 = _fly(replace(quiet, setpoint_latency=2.0), actions)
    np.testing.assert_allclose(true2[2:], true0[:-2], atol=1e-5)
    np.testing.assert_allclose(true2[:2, 3], 0.0, atol=1e-5)  # no horizontal speed before it arrives
    seen3, true3 = _fly(replace(quiet, observation_latency=3.0), actions)
    np.testing.assert_allclose(true3, true0, atol=1e-6)  # observation latency does not move the vehicle...
    np.testing.assert_allclose(seen3[3:], true0[:-3], atol=1e-6)  # ...the agent sees it 3 steps late
    _, true_half = _fly(replace(quiet, setpoint_latency=1.5), actions)
    _, true1 = _fly(replace(quiet, setpoint_latency=1.0), actions)
    x0, xh, x2 = true1[:, 0], true_half[:, 0], true2[:, 0]
    assert np.all((xh[3:] < x0[3:]) & (xh[3:] > x2[3:]))


def _welch(x: np.ndarray, dt: float, segment: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD in units^2/Hz, averaged over Hann-windowed half-overlapping segments."""
    window = np.hanning(segment)
    starts = range(0, len(x) - segment + 1, segment // 2)
    spectra = [
        np.abs(np.fft.rfft(window * (x[s : s + segment] - x[s : s + segment].mean()))) ** 2 for s in starts
    ]
    psd = 2.0 * np.mean(spectra, axis=0) * dt / np.sum(window**2)
    return np.fft.rfftfreq(segment, dt), psd


def test_turbulence_spectrum_matches_dryden():
    """Longitudinal and lateral turbulence at 3 m in a 7.7 m/s W20 (FIELD's light turbulence):
    the Welch spectrum of 2^17 steps of 0.1 s, in bands from 0.01 to 1 Hz, within 20 % of
    MIL-F-8785C's Dryden spectra (one-sided, per Hz)."""
    dt, n = 0.1, 2**17
    d = rl.dryden(7.7, 3.0)
    keys = jax.random.split(jax.random.PRNGKey(1), n)

    def body(x, key):
        x, uv = rl.turbulence_step(d, x, key, dt)
        return x, uv

    x0 = jnp.array([0.0, 0.0, 0.0])
    _, uv = jax.jit(lambda k: jax.lax.scan(body, x0, k))(keys)
    uv = np.asarray(uv)
    freq, psd_u = _welch(uv[:, 0], dt, 4096)
    _, psd_v = _welch(uv[:, 1], dt, 4096)
    sigma, length, speed = float(d.sigma_u), float(d.length_u), float(d.speed)
    t = length / speed
    x = 2 * np.pi * freq * t
    dryden_u = 4 * sigma**2 * t / (1 + x**2)
    dryden_v = 2 * sigma**2 * t * (1 + 3 * x**2) / (1 + x**2) ** 2
    edges = np.geomspace(0.01, 1.0, 8)
    for measured, expected in ((psd_u, dryden_u), (psd_v, dryden_v)):
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            band = (freq >= lo) & (freq < hi)
            ratio = measured[band].mean() / expected[band].mean()
            assert 0.8 < ratio < 1.2, (lo, hi, ratio)
    np.testing.assert_allclose(uv.std(axis=0), [sigma, float(d.sigma_v)], rtol=0.1)
    assert math.isclose(sigma, 0.1 * 7.7 / (0.177 + 0.000823 * 3.0 / 0.3048) ** 0.4, rel_tol=1e-6)


def test_off_is_none_and_changes_nothing():
    """ "off" compiles nothing in (realism None: the same EnvParams and program as before); the
    all-zero ``OFF`` pytree, which a mixed batch uses, gives the same flight to float32 rounding
    (its vehicle facts are traced values, not folded constants)."""
    assert rl.from_options("off") is None and rl.from_options(None) is None
    assert gym.make("uavland/Landing-v0", realism="off").unwrapped.params == functional.EnvParams()
    assert TrainConfig(realism="off").realism == "off"
    actions = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, (30, 2)), jnp.float32)
    task = landing.LandingParams()
    seen_none, true_none = _fly(None, actions, task)
    seen_off, true_off = _fly(rl.OFF, actions, task)
    np.testing.assert_allclose(true_off, true_none, atol=1e-5)
    np.testing.assert_allclose(seen_off, seen_none, atol=1e-5)


def test_a_batch_mixes_presets():
    """One vmapped program: vehicle 0 flies OFF (the nominal flight), 1 SITL, 2 FIELD."""
    batch = rl.stack([rl.OFF, rl.SITL, rl.FIELD])
    task = landing.LandingParams()
    start = jnp.array([1.0, -1.0, 3.0])

    def fly(r, key):
        params = functional.EnvParams(task=task, realism=r)
        state, _ = functional.reset_to(params, start, key)
        step = lambda s, _: (functional.step(params, s, jnp.array([0.3, 0.0]))[0], None)  # noqa: E731
        return jax.lax.scan(step, state, None, length=5)[0].sim.position

    positions = jax.jit(jax.vmap(fly, in_axes=(0, None)))(batch, jax.random.PRNGKey(2))
    params = functional.EnvParams(task=task)
    state, _ = functional.reset_to(params, start)
    step = lambda s, _: (functional.step(params, s, jnp.array([0.3, 0.0]))[0], None)  # noqa: E731
    nominal = jax.jit(lambda s: jax.lax.scan(step, s, None, length=5)[0].sim.position)(state)
    np.testing.assert_allclose(positions[0], nominal, atol=1e-5)
    assert not np.allclose(positions[1], positions[2])


@pytest.mark.parametrize("preset", ["off", "sitl", "field"])
def test_check_env_is_clean_with_each_preset(preset):
    env = gym.make("uavland/Landing-v0", realism=preset)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert np.all(np.isfinite(obs))


def test_make_vec_takes_a_preset():
    vec = gym.make_vec("uavland/Landing-v0", num_envs=3, realism="sitl")
    obs, _ = vec.reset(seed=0)
    obs, *_ = vec.step(np.zeros((3, 2), np.float32))
    assert obs.shape == (3, 6) and np.all(np.isfinite(obs))


def test_bad_values_are_named():
    with pytest.raises(
        ValueError, match=r"unknown realism preset 'gazebo'; valid: \['field', 'off', 'sitl'\]"
    ):
        gym.make("uavland/Landing-v0", realism="gazebo")
    with pytest.raises(ValueError, match=r"setpoint_latency must lie in \[0, 4\]"):
        rl.from_options(replace(rl.SITL, setpoint_latency=5.0))
    with pytest.raises(ValueError, match="realism must be one of"):
        TrainConfig(realism="gazebo")
    with pytest.raises(ValueError, match="not backend 'mujoco'"):
        gym.make("uavland/Landing-v0", realism="sitl", backend="mujoco")


def _random_run(directory):
    """A run folder in ``uavland train``'s formats with a random 16-unit actor (the CLI's paths,
    not learning, are under test)."""
    import json

    from uavland import policy as deploy
    from uavland.agents import config, run

    rng = np.random.default_rng(0)
    layers = [(rng.normal(0, 0.3, (6, 16)), np.zeros(16)), (rng.normal(0, 0.3, (16, 2)), np.zeros(2))]
    (directory / run.CONFIG).write_text(json.dumps(config.to_dict(config.default_config("sac"))))
    run.save_policy(directory, deploy.Policy(layers, {"format": deploy.FORMAT, "algo": "sac"}))
    return directory


@pytest.mark.slow  # three compilations of a realism rollout: ~110 s of CPU on the 2-core machine
def test_eval_command_flies_a_run_under_each_preset(tmp_path, capsys):
    """``uavland eval DIR --realism PRESET``: the run's policy and the baselines under the preset,
    every policy on the same draws, written to eval_<preset>.json; a preset is one compilation
    for all (the second preset reuses it)."""
    import json

    from uavland.agents import evaluate
    from uavland.cli import agent_commands
    from uavland.cli.main import main

    assert agent_commands.REALISM_PRESETS == tuple(rl.PRESETS)
    directory = _random_run(tmp_path)
    seen = {}
    for preset in ("sitl", "field"):
        assert main(["eval", str(directory), "--episodes", "6", "--realism", preset, "--json"]) == 0
        seen[preset] = json.loads(capsys.readouterr().out)
        written = json.loads((directory / f"eval_{preset}.json").read_text())
        assert written["realism"] == preset and written["results"] == seen[preset]
        assert set(seen[preset]) == {"sac", "zero-action", "pd"}
    assert not (directory / "eval.json").exists()
    # the same draws again give the same numbers
    assert evaluate.evaluate_run(directory, 6, 1, realism="sitl") == seen["sitl"]
    # and the presets change the flights: field's wind, ground effect and vehicles against sitl
    assert abs(seen["field"]["pd"]["mean_return"] - seen["sitl"]["pd"]["mean_return"]) > 1e-2
    moving = ["eval", str(directory), "--realism", "sitl", "--env", "uavland/MovingPlatform-v0"]
    assert main(moving) == 2  # realism is for the static task


@pytest.mark.slow  # a realism rollout of PD compiled, 2 x 100 episodes flown
def test_compare_tests_every_run_under_realism_presets(tmp_path, capsys):
    """``uavland compare --realism off,sitl``: after training, every run's final policy flies
    the presets on fresh starts (seed 1, ``uavland eval``'s), stored per run in results.json and
    tabled in REALISM.md."""
    import json

    from uavland import baselines, evaluation
    from uavland.agents import run
    from uavland.cli.main import main

    out = tmp_path / "cmp"
    argv = ["compare", "--algos", "pd", "--episodes", "10", "--eval-every", "10", "--seeds", "2",
            "--workers", "1", "--realism", "off,sitl", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    data = json.loads((out / "results.json").read_text())
    tests = [r["realism_tests"] for r in data["runs"]["pd"].values()]
    assert len(tests) == 2 and tests[0] == tests[1] and set(tests[0]) == {"off", "sitl"}
    params = functional.EnvParams()
    starts = evaluation.default_starts(params, jax.random.PRNGKey(1), 100)
    nominal = evaluation.summarize(run.fly(baselines.PDLandingController(), params, starts))
    assert tests[0]["off"] == pytest.approx(nominal)  # "off" is uavland eval's nominal flight
    # the 150 ms setpoint latency costs PD the red square, not the platform (docs/realism.md)
    assert tests[0]["sitl"]["red_zone_rate"] < tests[0]["off"]["red_zone_rate"] - 0.3
    assert tests[0]["sitl"]["success_rate"] >= 0.95
    table = (out / "REALISM.md").read_text()
    assert "| pd | sitl | 2 | " in table and "| pd | off | 2 | 1.00 [0.98, 1.00] |" in table
    capsys.readouterr()
    bad = ["compare", "--algos", "pd", "--realism", "gazebo", "--out", str(tmp_path / "x")]
    assert main(bad) == 2 and "--realism takes presets of" in capsys.readouterr().err


@pytest.mark.slow  # a tiny SAC trained (compiled) and its final policy flown under "sitl"
def test_compare_tests_a_learners_final_policy_as_eval_would():
    """A learner's realism test is its final policy as ``uavland eval --realism`` flies the
    deployed ``policy.npz`` (the numpy actor of the same weights)."""
    from uavland import evaluation
    from uavland.agents import run
    from uavland.experiments import runs

    schedule = runs.Schedule(episodes=8, eval_every=8, eval_episodes=100)
    options = {"agent.hidden_sizes": [16], "agent.batch_size": 32, runs.REALISM_TESTS: ["sitl"]}
    (result,) = runs.train_seeds("sac", [0], schedule, options)
    config = runs.agent_config("sac", schedule, options)
    out = runs._compiled_train(config)(jax.vmap(jax.random.PRNGKey)(jnp.asarray([0], jnp.uint32)))
    deployed = run.to_policy(config, jax.tree.map(lambda x: x[0], out.carry.agent), 8)
    params = replace(functional.EnvParams(), realism=rl.SITL)
    key = jax.random.PRNGKey(1)
    starts = evaluation.default_starts(params, key, 100)
    expected = run.fly(deployed, params, starts, keys=evaluation.condition_keys(key, 100))
    assert result.realism_tests["sitl"] == pytest.approx(evaluation.summarize(expected), abs=1e-5)
    assert set(result.realism_tests) == {"sitl"} and result.config["realism"] == "off"
