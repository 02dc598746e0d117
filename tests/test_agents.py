"""The agents (issue 3): each learns, time limits bootstrap, runs are deterministic and resumable."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from agent_envs import ConstantReward, ReachOrigin, mean_return, time_limited

from uavland.agents import algorithm, common, config, fast, general, networks, records, replay


def small(algo: str, **train) -> config.TrainConfig:
    """A small config for the tiny test envs (SB3's habit: small nets, short runs)."""
    base = config.default_config(
        algo,
        **{
            "episodes": 40,
            "warmup_episodes": 2,
            "updates_per_transition": 1.0,
            "num_envs": 1,
            "eval_every": 1,
            "buffer_size": 5000,
            **train,
        },
    )
    # One-step targets and batches of 256 (the paper preset's), not the landing defaults': these
    # envs test each algorithm's losses; the landing defaults are tested in test_agents_run.py.
    agent = dataclasses.replace(
        base.agent, hidden_sizes=(32, 32), tau=0.02, actor_lr=1e-3, batch_size=256, n_steps=1
    )
    return dataclasses.replace(base, agent=agent)


# ---- the shared parts ------------------------------------------------------------------------------


def test_replay_buffer_keeps_valid_rows_in_order_and_wraps():
    buffer = replay.init(5, 1, 1)

    def rows(values):
        v = jnp.asarray(values, jnp.float32)
        return replay.Batch(v[:, None], v[:, None], v, v[:, None], v * 0)

    buffer = replay.add(buffer, rows([1, 2, 3, 4]), jnp.array([True, False, True, True]))
    assert int(buffer.size) == 3 and int(buffer.position) == 3
    np.testing.assert_array_equal(buffer.data.reward[:3], [1, 3, 4])
    buffer = replay.add(buffer, rows([5, 6, 7]), jnp.array([True, True, True]))
    assert int(buffer.size) == 5 and int(buffer.position) == 1  # the oldest (1) was overwritten by 7
    np.testing.assert_array_equal(buffer.data.reward, [7, 3, 4, 5, 6])
    batch = replay.sample(buffer, jax.random.PRNGKey(0), 64)
    assert set(np.asarray(batch.reward).tolist()) <= {3.0, 4.0, 5.0, 6.0, 7.0}


def _n_step_rows(rewards, terminated_last, gamma, n, idle=2):
    """A 1-D episode (observation t at step t) pushed step by step through ``replay.push``, then
    ``idle`` steps of the grounded vehicle: the stored transitions in the order they completed."""
    win, stored = replay.window(1, n, 1, 1), []
    steps = len(rewards)
    for t in range(steps + idle):
        flying = t < steps
        win, rows, valid = replay.push(
            win, jnp.full((1, 1), t, jnp.float32), jnp.full((1, 1), t, jnp.float32),
            jnp.asarray([rewards[t] if flying else 99.0]), jnp.full((1, 1), t + 1.0),
            jnp.asarray([flying and t == steps - 1 and terminated_last]),
            jnp.asarray([flying and t == steps - 1 and not terminated_last]), jnp.asarray([flying]), gamma,
        )  # fmt: skip
        stored += [jax.tree.map(lambda x, i=i: float(np.asarray(x)[i].reshape(-1)[0]), rows)
                   for i in np.flatnonzero(np.asarray(valid))]  # fmt: skip
    return stored


def test_n_step_returns_stop_at_a_termination_inside_the_window():
    """3-step returns of a 4-step episode that ends in touchdown: each step is stored as soon as
    its window closes (step 0 after step 2, the rest at the touchdown), the last two windows are
    cut by it and do not bootstrap; the idle steps after it store nothing."""
    g = 0.9
    rows = _n_step_rows([1.0, 2.0, 3.0, 4.0], terminated_last=True, gamma=g, n=3)
    assert [r.obs for r in rows] == [0, 1, 2, 3]
    np.testing.assert_allclose(
        [r.reward for r in rows], [1 + g * 2 + g * g * 3, 2 + g * 3 + g * g * 4, 3 + g * 4, 4], rtol=1e-6
    )
    np.testing.assert_allclose([r.next_obs for r in rows], [3, 4, 4, 4])  # the observation after the window
    np.testing.assert_allclose([r.discount for r in rows], [g**3, 0.0, 0.0, 0.0], rtol=1e-6)


def test_n_step_transitions_are_stored_when_their_window_closes():
    """With n = 3 step t's transition enters the buffer at step t + 2, not at the episode's end:
    ``push`` returns it then, and the fast path's updates of the next step sample it."""
    win, when = replay.window(1, 3, 1, 1), []
    for t in range(6):
        win, rows, valid = replay.push(
            win, jnp.full((1, 1), t, jnp.float32), jnp.zeros((1, 1)), jnp.ones(1), jnp.full((1, 1), t + 1.0),
            jnp.asarray([False]), jnp.asarray([False]), jnp.asarray([True]), 0.9,
        )  # fmt: skip
        when += [(t, float(rows.obs[i, 0])) for i in np.flatnonzero(np.asarray(valid))]
    assert when == [(2, 0.0), (3, 1.0), (4, 2.0), (5, 3.0)]


def test_storing_each_step_stores_the_round_end_transitions_sooner():
    """A warm-up round (random actions: the same flights either way) leaves the same n-step
    transitions in the buffer whether each step is stored when its window closes or the round's
    episodes at its end; only the order they were stored in differs."""
    cfg = config.default_config("ddpg", episodes=8)  # the storing is the same for every algorithm
    cfg = dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent, hidden_sizes=(16,), batch_size=32))
    carry = fast.init_carry(cfg, jax.random.PRNGKey(3))

    def stored(store_each_step):
        c = dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent, store_each_step=store_each_step))
        after, (log, _) = jax.jit(lambda carry: fast.run_round(c, carry))(carry)
        d, size = after.buffer.data, int(after.buffer.size)
        assert size == int(np.sum(log.length))  # every step the vehicles flew
        fields = (d.obs, d.action, d.reward, d.next_obs, d.discount)
        rows = np.concatenate([np.asarray(x[:size]).reshape(size, -1) for x in fields], 1)
        return rows[np.lexsort(rows.T[::-1])]

    np.testing.assert_allclose(stored(True), stored(False), rtol=0, atol=1e-5)


def test_an_old_run_config_resumes_as_it_trained():
    """A run recorded before ``agent.store_each_step`` existed stored at the round's end: its full
    config.json loads with False; a partial config file gets the algorithm's default."""
    recorded = config.to_dict(config.default_config("sac"))
    del recorded["agent"]["store_each_step"]
    assert config.from_dict(recorded).agent.store_each_step is False
    assert config.from_dict({"algo": "sac", "agent": {"n_steps": 3}}).agent.store_each_step is True


def test_n_step_returns_bootstrap_through_a_truncation():
    """The same episode cut by the time limit: the shortened windows bootstrap with gamma^m."""
    g = 0.9
    rows = _n_step_rows([1.0, 2.0, 3.0, 4.0], terminated_last=False, gamma=g, n=3)
    np.testing.assert_allclose([r.next_obs for r in rows], [3, 4, 4, 4])
    np.testing.assert_allclose([r.discount for r in rows], [g**3, g**3, g**2, g], rtol=1e-6)
    one = _n_step_rows([1.0, 2.0, 3.0, 4.0], terminated_last=True, gamma=g, n=1)
    np.testing.assert_allclose([r.reward for r in one], [1, 2, 3, 4])  # n = 1: the one-step transition
    np.testing.assert_allclose([r.discount for r in one], [g, g, g, 0.0], rtol=1e-6)


def test_updates_per_transition_is_the_same_ratio_on_both_paths():
    """updates_due earns floor(k * ratio) updates over k transitions, whatever the chunks; the fast
    path's agent makes exactly that many over a run, idle steps after touchdown earning none."""
    from uavland.agents import updates

    cfg = config.default_config("td3", updates_per_transition=0.5)
    chunks = [3, 1, 4, 1, 5]
    done = np.cumsum([0, *chunks])
    earned = sum(int(updates.updates_due(cfg, a, b)) for a, b in zip(done, done[1:], strict=False))
    assert earned == int(done[-1] * 0.5)
    train = config.default_config("td3", episodes=16, eval_every=8, warmup_episodes=4, eval_episodes=4,
                                  updates_per_transition=2.0)  # fmt: skip
    train = dataclasses.replace(
        train, agent=dataclasses.replace(train.agent, hidden_sizes=(16,), batch_size=32)
    )
    out = jax.jit(fast.make_train(train))(jax.random.PRNGKey(0))
    lengths = np.asarray(out.logs.episodes.length).reshape(-1)  # every training episode, in order
    learned = lengths[train.warmup_episodes :].sum()  # transitions after the warm-up rounds
    assert lengths.min() < train.task.max_steps  # some vehicles touched down early: idle steps
    assert int(out.carry.agent.updates) == 2 * learned


def test_layer_norm_critics_are_invariant_to_the_scale_of_a_hidden_layer():
    """agent.critic_layer_norm: each hidden layer is normalised before its ReLU, so scaling a
    layer's weights and bias by a positive factor leaves the Q values unchanged (without the
    norm they change), and the actor keeps its plain layers (deployable as before)."""
    cfg = config.SACConfig(critic_layer_norm=True)
    state = algorithm("sac").init(cfg, jax.random.PRNGKey(0), 6, 2)
    obs, action = jax.random.normal(jax.random.PRNGKey(1), (32, 6)), jnp.zeros((32, 2))
    scaled = jax.tree.map(lambda x: x, state.critics)
    scaled[0] = {**scaled[0], "w": 7.0 * scaled[0]["w"], "b": 7.0 * scaled[0]["b"]}
    q, q_scaled = networks.q_values(state.critics, obs, action), networks.q_values(scaled, obs, action)
    np.testing.assert_allclose(q, q_scaled, rtol=1e-4, atol=1e-4)
    plain = algorithm("sac").init(config.SACConfig(critic_layer_norm=False), jax.random.PRNGKey(0), 6, 2)
    plain_scaled = [{**plain.critics[0], "w": 7.0 * plain.critics[0]["w"], "b": 7.0 * plain.critics[0]["b"]},
                    *plain.critics[1:]]  # fmt: skip
    changed = networks.q_values(plain_scaled, obs, action) - networks.q_values(plain.critics, obs, action)
    assert np.abs(changed).max() > 1e-2
    assert all("ln_scale" not in layer for layer in state.actor)
    assert all("ln_scale" in layer for layer in state.critics[:-1]) and "ln_scale" not in state.critics[-1]


def test_soft_update_and_alpha_schedule():
    target, online = {"w": jnp.zeros(3)}, {"w": jnp.ones(3)}
    np.testing.assert_allclose(common.soft_update(target, online, 0.25)["w"], 0.25)  # eqs. 8-9
    alphas = [float(common.scheduled_alpha(0.2, 0.02, 100, jnp.asarray(u))) for u in (0, 50, 100, 500)]
    np.testing.assert_allclose(alphas, [0.2, 0.11, 0.02, 0.02], rtol=1e-6)
    assert float(common.scheduled_alpha(0.2, None, 0, jnp.asarray(10))) == pytest.approx(0.2)


def test_squashed_gaussian_log_prob_matches_change_of_variables():
    actor = networks.actor_init(jax.random.PRNGKey(0), 3, 2, (8,), gaussian=True)
    obs = jax.random.normal(jax.random.PRNGKey(1), (4, 3))
    action, log_prob = networks.gaussian_sample(actor, obs, jax.random.PRNGKey(2))
    mean, log_std = networks.gaussian_head(actor, obs)
    u = jnp.arctanh(jnp.clip(action, -0.999999, 0.999999))
    expected = jnp.sum(
        jax.scipy.stats.norm.logpdf(u, mean, jnp.exp(log_std)) - jnp.log(1 - jnp.tanh(u) ** 2), -1
    )
    np.testing.assert_allclose(log_prob, expected, rtol=1e-3, atol=1e-3)
    assert np.all(np.abs(np.asarray(networks.policy_action(actor, obs, gaussian=True))) <= 1)


# ---- each algorithm learns a small task (SB3's test_performance habit) -----------------------------


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "sac-v"])
def test_each_algorithm_learns_to_reach_the_origin(algo):
    env = time_limited(ReachOrigin(), 10)
    before = mean_return(lambda obs: np.zeros(1, np.float32), env)  # doing nothing: ~ -7.5
    run = general.train_gym(env, small(algo))
    after = mean_return(run.policy(), env)
    assert before < -6.0
    assert after > -1.5, f"{algo} reached {after:.2f} (zero action {before:.2f}, best ~ -0.4)"


# ---- time limits: truncation bootstraps, termination does not (SB3 test_infinite_horizon) ---------


def _q_of_visited_states(run) -> np.ndarray:
    obs = jnp.eye(4, dtype=jnp.float32)
    agent = run.agent
    action = algorithm(run.config.algo).act(agent.actor, obs)
    return np.asarray(networks.q_values(agent.critics, obs, action)).mean(axis=0)


def _bootstrap_config(algo: str) -> config.TrainConfig:
    cfg = small(algo, episodes=60, updates_per_transition=2.0)
    agent = dataclasses.replace(cfg.agent, gamma=0.5, critic_lr=3e-3)
    if algo == "sac":  # a negligible entropy bonus, so that Q is the plain discounted return
        agent = dataclasses.replace(agent, learn_alpha=False, alpha=1e-4)
    return dataclasses.replace(cfg, agent=agent)


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_truncation_bootstraps_so_q_approaches_one_over_one_minus_gamma(algo):
    # Reward 1 forever, cut at 8 steps by a TimeLimit: Q must reach 1 / (1 - gamma) = 2. Without
    # bootstrapping at the cut the last state of an episode would learn Q = 1 and the mean ~1.6.
    run = general.train_gym(time_limited(ConstantReward(), 8), _bootstrap_config(algo))
    np.testing.assert_allclose(_q_of_visited_states(run), 2.0, atol=0.2)


def test_termination_does_not_bootstrap():
    # Reward 1 then termination after 1 step (a touchdown): Q = 1, not 2.
    run = general.train_gym(time_limited(ConstantReward(terminate_after=1), 8), _bootstrap_config("td3"))
    assert _q_of_visited_states(run)[0] == pytest.approx(1.0, abs=0.15)


# ---- the general path resumes -----------------------------------------------------------------------


def test_general_path_resumes_bit_identically_from_a_saved_checkpoint(tmp_path):
    """A run stopped after episode 7 and resumed from its checkpoint file (a fresh process would
    do the same) ends exactly where the uninterrupted run ends: agent, buffer, key and episodes."""
    from uavland.agents import checkpoint

    cfg = small("sac", episodes=12, warmup_episodes=2)
    env = time_limited(ReachOrigin(), 10)
    saved = {}

    def keep(state):
        saved[int(state.episodes)] = state
        checkpoint.save(tmp_path / f"ep{int(state.episodes)}.npz", state, {"algo": cfg.algo})

    whole = general.train_gym(env, cfg, on_checkpoint=keep, checkpoint_every=7)
    assert sorted(saved) == [7, 12]  # every 7 episodes and after the last
    template = general.init_state(cfg, *general.spaces_of(env))
    state, _ = checkpoint.load(tmp_path / "ep7.npz", template)
    resumed = general.train_gym(time_limited(ReachOrigin(), 10), cfg, start=state)
    assert [e["episode"] for e in resumed.episodes] == list(range(8, 13))
    assert resumed.episodes == whole.episodes[7:]
    for a, b in zip(jax.tree.leaves(whole.state), jax.tree.leaves(resumed.state), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="already has 12 episodes, more than episodes=8"):
        general.train_gym(env, dataclasses.replace(cfg, episodes=8), start=saved[12])



def test_general_path_hands_over_the_last_finished_episode_when_the_env_fails():
    """A vehicle that stops answering mid-episode: ``on_checkpoint`` gets the state as of the last
    finished episode (once), and the env's exception goes on, unchanged, to the caller."""

    class Lost(RuntimeError):
        pass

    class FailsInEpisode(ReachOrigin):
        resets = 0

        def reset(self, **kwargs):
            self.resets += 1
            return super().reset(**kwargs)

        def step(self, action):
            if self.resets == 4:
                raise Lost("the vehicle stopped answering")
            return super().step(action)

    handed = []
    with pytest.raises(Lost, match="stopped answering") as failure:
        general.train_gym(time_limited(FailsInEpisode(), 5), small("td3", episodes=6, warmup_episodes=2),
                          on_checkpoint=handed.append, checkpoint_every=2)  # fmt: skip
    assert [int(state.episodes) for state in handed] == [2, 3]  # the checkpoint at 2, then the last one
    assert vars(failure.value) == {}  # nothing attached to the env's exception


# ---- the fast path ---------------------------------------------------------------------------------


def test_fast_path_trains_several_seeds_in_one_vmapped_call():
    cfg = config.default_config("td3", episodes=8, warmup_episodes=4, eval_episodes=10, buffer_size=2000)
    cfg = dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent, hidden_sizes=(16,), batch_size=32))
    out = jax.jit(jax.vmap(fast.make_train(cfg)))(jax.random.split(jax.random.PRNGKey(0), 2))
    a, b = (jax.tree.map(lambda x, i=i: np.asarray(x[i]), out.logs) for i in range(2))
    episodes_a = records.episode_records(a)
    assert [e["episode"] for e in episodes_a] == list(range(1, 9))
    assert all(1 <= e["length"] <= 40 for e in episodes_a)
    assert episodes_a != records.episode_records(b)  # different seeds, different runs
    evals = records.evaluation_records(a, cfg.eval_every)
    assert [e["episode"] for e in evals] == [8] and evals[0]["episodes"] == 10
    # Learning started after the 4 warm-up episodes: one update per transition of the second round.
    learned = [sum(e["length"] for e in records.episode_records(x)[4:]) for x in (a, b)]
    assert np.asarray(out.carry.agent.updates).tolist() == learned


def test_domain_randomised_training_keeps_nominal_evaluations():
    """``randomization`` changes the training episodes (their vehicle, wind and sensor noise), not
    the evaluation, which always flies the nominal vehicle from the same starts."""

    def run(randomization):
        cfg = config.default_config(
            "td3", episodes=4, warmup_episodes=4, eval_every=4, eval_episodes=10, buffer_size=2000,
            randomization=randomization,
        )  # fmt: skip
        cfg = dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent, hidden_sizes=(16,)))
        return jax.tree.map(np.asarray, jax.jit(fast.make_train(cfg))(jax.random.PRNGKey(0)).logs)

    nominal, robust = run("off"), run("robust")
    # Warm-up episodes fly the same random actions from the same starts: only the vehicle differs.
    assert not np.array_equal(nominal.episodes.episode_return, robust.episodes.episode_return)
    # No learning yet, so the same initial actor flies the same nominal evaluation.
    np.testing.assert_array_equal(nominal.evaluation.episode_return, robust.evaluation.episode_return)
    assert (
        config.from_dict(config.to_dict(config.default_config("sac", randomization="harsh"))).randomization
        == "harsh"
    )
    with pytest.raises(ValueError, match="robust"):
        config.default_config("sac", randomization="stormy")


def test_episodes_to_solve_is_the_first_evaluation_meeting_spec_section_5():
    rows = [
        {"episode": 8, "success_rate": 1.0, "red_zone_rate": 0.5},
        {"episode": 16, "success_rate": 0.94, "red_zone_rate": 0.9},
        {"episode": 24, "success_rate": 0.95, "red_zone_rate": 0.8},
        {"episode": 32, "success_rate": 1.0, "red_zone_rate": 1.0},
    ]
    assert records.episodes_to_solve(rows) == 24
    assert records.episodes_to_solve(rows[:2]) is None


def test_configs_reject_bad_values_with_the_valid_ones():
    with pytest.raises(ValueError, match="multiple of eval_every=8"):
        fast.make_train(config.default_config("sac", episodes=100))  # its logs stack equal blocks
    with pytest.raises(ValueError, match="algo must be one of"):
        config.default_config("ppo")
    with pytest.raises(KeyError, match="valid keys"):
        config.from_dict({"algo": "td3", "agent": {"alpha": 0.1}})
    values = config.apply_overrides(
        {"algo": "sac"}, ["agent.batch_size=64", "num_envs=2", "task.descent_gain=1"]
    )
    cfg = config.from_dict({**values, "episodes": 16, "warmup_episodes": 2, "eval_every": 8})
    assert (cfg.agent.batch_size, cfg.num_envs, cfg.task.descent_gain) == (64, 2, 1.0)
    assert config.from_dict(config.to_dict(cfg)) == cfg


def test_paper_preset_restores_the_paper_comparison_configuration():
    from uavland.agents import presets
    from uavland.cli.compare_commands import build_config as compare_config
    from uavland.cli.main import build_parser

    args = build_parser().parse_args(
        ["train", "--algo", "td3", "--preset", "paper", "--set", "agent.tau=0.01"]
    )
    from uavland.cli.agent_commands import build_config

    paper = build_config(args)
    assert paper.agent.hidden_sizes == (64, 64) and paper.agent.n_steps == 1 and paper.agent.batch_size == 256
    assert paper.agent.tau == 0.01  # --set applies on top of the preset
    assert paper.agent.exploration_noise == 0.1 and not paper.agent.critic_layer_norm
    assert config.default_config("td3").agent.n_steps > 1  # the defaults are not the paper's
    sweep = compare_config(build_parser().parse_args(
        ["compare", "--algos", "sac,pd", "--preset", "paper", "--out", "x"]))  # fmt: skip
    assert sweep.options["sac"]["agent.hidden_sizes"] == [64, 64] and "pd" not in sweep.options
    assert "agent.exploration_noise" not in sweep.options["sac"]  # a key SAC does not have
    with pytest.raises(ValueError, match="valid presets"):
        presets.overrides("fast", "sac")


@pytest.mark.parametrize(
    "override, message",
    [
        ("agent.gamma=abc", "agent.gamma must be float in (0.0, 1.0], got 'abc'"),
        ("agent.gamma=1.5", "agent.gamma must be float in (0.0, 1.0]"),
        ("agent.tau=2", "agent.tau must be float in (0.0, 1.0]"),
        ("agent.actor_lr=-1", "agent.actor_lr must be float in (0.0, inf)"),
        ("agent.batch_size=-5", "agent.batch_size must be int in [1, inf), got -5"),
        ("agent.hidden_sizes=64", "agent.hidden_sizes must be a non-empty list of positive ints"),
        ("task.descent_gain=-1", "descent_gain"),
        ("episodes=1.5", "training.episodes must be int, got 1.5"),
    ],
)
def test_train_refuses_bad_settings_before_a_run_folder_exists(tmp_path, capsys, override, message):
    from uavland.cli.main import main

    out = tmp_path / "run"
    assert main(["train", "--algo", "sac", "--set", override, "--out", str(out), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # nothing left behind: the same command with a good value just works


def _cli_choices(option: str) -> dict[str, tuple]:
    """Every subcommand's choices of ``option`` in ``uavland``'s parser: command path -> choices."""
    import argparse

    from uavland.cli.main import build_parser

    found = {}

    def walk(parser, path):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, (*path, name))
            elif option in action.option_strings:
                found[" ".join(path)] = tuple(action.choices)

    walk(build_parser(), ())
    return found


def test_one_registry_entry_per_algorithm_name():
    from uavland.agents import ALGORITHMS, names

    assert tuple(ALGORITHMS) == tuple(config.AGENT_CONFIGS) == names.ALGORITHMS
    for name, algo in ALGORITHMS.items():
        assert algo.config is config.AGENT_CONFIGS[name], name
        assert all(callable(getattr(algo.module, f)) for f in ("init", "explore", "update")), name
        # The deterministic action: one number per action dimension, and the deployed layers fly it.
        agent = algo.init(algo.config(hidden_sizes=(8,)), jax.random.PRNGKey(0), 6, 2)
        obs = jax.random.normal(jax.random.PRNGKey(1), (5, 6))
        action = np.asarray(algo.act(agent.actor, obs))
        assert action.shape == (5, 2), name
        x = np.asarray(obs)
        for i, (w, b) in enumerate(algo.deployed_layers(agent.actor)):
            x = x @ w + b
            x = np.maximum(x, 0.0) if i < len(agent.actor) - 1 else np.tanh(x)
        np.testing.assert_allclose(x, action, atol=1e-6, err_msg=name)
    # The CLI offers exactly the registry's algorithms wherever it takes --algo.
    choices = _cli_choices("--algo")
    assert {"train", "ros train"} <= set(choices)
    assert all(c == names.ALGORITHMS for c in choices.values()), choices


def test_comparison_learners_are_algorithms_or_named_variants():
    from uavland.agents import names, presets
    from uavland.experiments import runs

    for name in names.COMPARISON:
        algo, preset = names.VARIANTS.get(name, (name, None))
        assert algo in names.ALGORITHMS, name
        assert preset is None or preset in presets.SCHEDULED, name
        assert runs.is_learner(name), name
