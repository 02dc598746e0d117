"""Training runs in a folder (issue 3): SAC lands, same seed same result, checkpoints and resume,
the deployment formats. One SAC run on the embedded simulator is shared by the tests here."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from uavland.agents import checkpoint, config, fast, run
from uavland.agents.evaluate import evaluate_run
from uavland.cli.main import main

#: The CI run: SAC with the default hyperparameters, on the default task, for 112 episodes (seed 0
#: solves at 72 and its training evaluations reach 96 % on red at 112).
CI_EPISODES = 112


def ci_config(**changes) -> config.TrainConfig:
    return config.default_config("sac", **{"episodes": CI_EPISODES, **changes})


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sac") / "run"
    run.train(ci_config(), out, progress=False)
    return out


def arrays(path: Path) -> dict[str, np.ndarray]:
    return checkpoint.read_npz(path)[0]


def assert_same_arrays(a: Path, b: Path) -> None:
    x, y = arrays(a), arrays(b)
    assert x.keys() == y.keys()
    for name in x:
        np.testing.assert_array_equal(x[name], y[name], err_msg=name)


def test_a_run_saved_before_layer_norm_reads_as_it_trained(tmp_path):
    """A config.json written before ``agent.critic_layer_norm`` existed trained plain critics: it
    reads back with the field off (not SAC's new default) and keeps the digest its policy and
    checkpoint recorded then, so `uavland eval` and `--resume` still take the folder."""
    import hashlib

    old = config.default_config("sac", episodes=8)
    old = dataclasses.replace(old, agent=dataclasses.replace(old.agent, critic_layer_norm=False))
    saved = config.to_dict(old)
    del saved["agent"]["critic_layer_norm"]
    (tmp_path / run.CONFIG).write_text(json.dumps(saved))
    read = run.read_config(tmp_path)
    assert read.agent.critic_layer_norm is False and config.SACConfig().critic_layer_norm is True
    then = {k: v for k, v in saved.items() if k not in ("episodes", "realism")}
    assert run.config_digest(read) == hashlib.sha256(json.dumps(then, sort_keys=True).encode()).hexdigest()
    assert run.config_digest(config.default_config("sac", episodes=8)) != run.config_digest(read)


def test_sac_lands_on_the_paper_task(sac_run):
    table = evaluate_run(sac_run, episodes=100, seed=1)  # starts the training never evaluated on
    assert table["sac"]["success_rate"] >= 0.9, table["sac"]
    # The learning test of the defaults (issue 9): within the CI's episodes SAC's last and best
    # policies land on the platform from >= 95 % and on red from >= 90 % of 100 fresh starts.
    for name in ("sac", "sac (best)"):
        assert table[name]["success_rate"] >= 0.95 and table[name]["red_zone_rate"] >= 0.9, table
    assert table["sac"]["success_rate"] > table["zero-action"]["success_rate"] + 0.3
    summary = json.loads((sac_run / run.SUMMARY).read_text())
    assert summary["episodes"] == CI_EPISODES
    rows = [json.loads(line) for line in (sac_run / "episodes.jsonl").read_text().splitlines()]
    assert [r["episode"] for r in rows] == list(range(1, CI_EPISODES + 1))


def test_same_seed_same_result_bit_for_bit(sac_run, tmp_path):
    run.train(ci_config(), tmp_path / "again", progress=False)
    assert_same_arrays(sac_run / run.CHECKPOINT, tmp_path / "again" / run.CHECKPOINT)
    assert (sac_run / "episodes.jsonl").read_text() == (tmp_path / "again" / "episodes.jsonl").read_text()


def test_resume_after_an_interruption_continues_bit_for_bit(sac_run, tmp_path):
    out = tmp_path / "resumed"
    run.train(ci_config(), out, progress=False, stop_after_blocks=3)
    # What a kill mid-block leaves behind: a half-written log line and a temporary file.
    with open(out / "episodes.jsonl", "a") as f:
        f.write('{"episode": 25, "episode_ret')
    (out / ".checkpoint.npz.tmp").write_bytes(b"partial")
    run.train(None, out, resume=True, progress=False)
    assert_same_arrays(sac_run / run.CHECKPOINT, out / run.CHECKPOINT)
    assert (sac_run / "episodes.jsonl").read_text() == (out / "episodes.jsonl").read_text()
    assert (sac_run / "evaluations.jsonl").read_text() == (out / "evaluations.jsonl").read_text()
    assert_same_arrays(sac_run / "best_policy.npz", out / "best_policy.npz")


def test_the_best_evaluated_policy_is_kept_beside_the_last(sac_run):
    from uavland import load_policy

    evaluations = [json.loads(line) for line in (sac_run / "evaluations.jsonl").read_text().splitlines()]
    scores = [run.evaluation_score(e) for e in evaluations]
    best = evaluations[int(np.argmax(scores))]  # argmax: the earliest of equal scores
    kept = load_policy(sac_run, best=True)
    assert kept.meta["episodes"] == best["episode"]
    if best["episode"] == CI_EPISODES:
        assert_same_arrays(sac_run / "best_policy.npz", sac_run / "policy.npz")


def test_save_load_round_trip_gives_identical_actions(sac_run):
    cfg = run.read_config(sac_run)
    template = fast.init_compiled(cfg, jax.random.PRNGKey(cfg.seed))
    carry, meta = checkpoint.load(sac_run / run.CHECKPOINT, template)
    assert meta["episodes_done"] == CI_EPISODES and meta["algo"] == "sac"
    obs = np.random.default_rng(0).uniform(-3, 3, (50, 6)).astype(np.float32)
    from uavland import load_policy

    deployed = load_policy(sac_run)
    np.testing.assert_allclose(deployed(obs), np.asarray(fast.policy_fn(cfg, carry.agent)(obs)), atol=1e-6)
    np.testing.assert_allclose(
        deployed(obs[0]), deployed(obs)[0], atol=1e-6
    )  # float32: a batch and a single row round apart


def test_atomic_checkpoint_write_survives_a_crash_mid_write(sac_run, tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.npz"
    checkpoint.save(path, {"a": np.arange(3)}, {"n": 1})

    def crash(*args):
        raise KeyboardInterrupt  # the process dies between writing the temporary file and renaming it

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        checkpoint.save(path, {"a": np.arange(3) * 10}, {"n": 2})
    monkeypatch.undo()
    data, meta = checkpoint.read_npz(path)
    assert meta["n"] == 1 and data["['a']"].tolist() == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.npz"]


def test_corrupt_or_mismatched_checkpoints_give_clear_errors(sac_run, tmp_path):
    cfg = run.read_config(sac_run)
    good = (sac_run / run.CHECKPOINT).read_bytes()
    (tmp_path / "cut.npz").write_bytes(good[: len(good) // 2])
    template = fast.init_compiled(cfg, jax.random.PRNGKey(0))
    with pytest.raises(checkpoint.CheckpointError, match="corrupt or truncated"):
        checkpoint.load(tmp_path / "cut.npz", template)
    other = config.default_config("td3", episodes=CI_EPISODES)
    with pytest.raises(checkpoint.CheckpointError, match="does not fit this run"):
        checkpoint.load(sac_run / run.CHECKPOINT, fast.init_compiled(other, jax.random.PRNGKey(0)))
    # A run folder whose config.json no longer matches its checkpoint.
    folder = tmp_path / "edited"
    folder.mkdir()
    (folder / run.CHECKPOINT).write_bytes(good)
    edited = {**config.to_dict(cfg), "eval_seed": 7}
    (folder / run.CONFIG).write_text(json.dumps(edited))
    with pytest.raises(checkpoint.CheckpointError, match=r"different config: \['eval_seed'\]"):
        run.train(None, folder, resume=True, progress=False)
    with pytest.raises(ValueError, match="already holds a run"):
        run.train(cfg, sac_run, progress=False)


def test_cli_eval_plot_and_onnx_export(sac_run, tmp_path, capsys):
    assert main(["eval", str(sac_run)]) == 0  # 100 starts of seed 1: the compilation of the test above
    out = capsys.readouterr().out
    assert "sac" in out and "zero-action" in out and "pd" in out
    assert json.loads((sac_run / "eval.json").read_text())["results"]["pd"]["success_rate"] == 1.0
    assert main(["plot", str(sac_run)]) == 0
    for name in ("reward.png", "reward.svg", "flights.png", "flights.svg"):
        assert (sac_run / name).stat().st_size > 1000
    onnx_file = tmp_path / "actor.onnx"
    assert main(["export", str(sac_run), "--onnx", str(onnx_file)]) == 0
    ort = pytest.importorskip("onnxruntime")
    from uavland import load_policy

    obs = np.random.default_rng(1).uniform(-3, 3, (64, 6)).astype(np.float32)
    session = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(session.run(["action"], {"obs": obs})[0], load_policy(sac_run)(obs), atol=1e-5)


def test_any_positive_number_of_episodes_trains_with_a_last_evaluation_at_the_end(tmp_path):
    """150 = 18 blocks of 8 and one of 6, whose last round flies 2 of the 4 vehicles. (The CI
    run's config, so the 8-episode block is the fixture's compiled program.)"""
    out = tmp_path / "odd"
    summary = run.train(ci_config(episodes=14), out, progress=False)
    episodes = [json.loads(line)["episode"] for line in (out / "episodes.jsonl").read_text().splitlines()]
    evaluations = [
        json.loads(line)["episode"] for line in (out / "evaluations.jsonl").read_text().splitlines()
    ]
    assert episodes == list(range(1, 15)) and evaluations == [8, 14] and summary["episodes"] == 14
    with pytest.raises(ValueError, match="short last block at episode 14"):
        run.train(None, out, resume=True, episodes=24, progress=False)
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        config.default_config("td3", episodes=0)


def test_train_resumes_after_sigkill(sac_run, tmp_path):
    """`uavland train` killed with SIGKILL after its first checkpoint resumes to the same result as
    the uninterrupted run (the fixture, same config)."""
    cli = [sys.executable, "-m", "uavland.cli.main", "train"]
    # The second process reuses the first one's compilation (the same executable, so the same bits).
    env = {
        **os.environ,
        "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "jax-cache"),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
    }
    killed = tmp_path / "killed"
    args = ["--algo", "sac", "--episodes", str(CI_EPISODES), "--out", str(killed), "--no-progress"]
    proc = subprocess.Popen([*cli, *args], env=env)
    try:
        deadline = time.monotonic() + 600
        while not (killed / run.CHECKPOINT).exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    done = checkpoint.read_npz(killed / run.CHECKPOINT)[1]["blocks_done"]
    assert done < CI_EPISODES // 8, "the run finished before it was killed: nothing was resumed"
    subprocess.run([*cli, "--resume", str(killed), "--no-progress"], check=True, env=env, timeout=600)
    assert_same_arrays(sac_run / run.CHECKPOINT, killed / run.CHECKPOINT)
    assert (sac_run / "episodes.jsonl").read_text() == (killed / "episodes.jsonl").read_text()


def test_demo_trains_evaluates_and_plots_in_one_command(tmp_path, capsys):
    """The README's main command, shortened: a run folder with the policy, the table against the
    baselines (last and best policy) and both plots."""
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--episodes", "8"]) == 0
    printed = capsys.readouterr().out
    assert "sac (best)" in printed and "zero-action" in printed and str(out / "flights.png") in printed
    results = json.loads((out / "eval.json").read_text())["results"]
    assert set(results) == {"sac", "sac (best)", "zero-action", "pd"}
    assert results["pd"]["success_rate"] == 1.0
    assert run.read_config(out).agent == config.default_config("sac").agent  # the demo is SAC's defaults
    for name in ("policy.npz", "best_policy.npz", "reward.png", "flights.png"):
        assert (out / name).stat().st_size > 1000


def copy_run(sac_run: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(sac_run, to, ignore=shutil.ignore_patterns("tb"))
    return to


def test_resume_without_a_checkpoint_is_refused_unless_starting_over(sac_run, tmp_path, capsys):
    """Issue 14, item 7: --resume with checkpoint.npz missing restarted from episode 1 without a
    word and rewrote episodes.jsonl."""
    lost = copy_run(sac_run, tmp_path / "lost")
    (lost / run.CHECKPOINT).unlink()
    log = (lost / "episodes.jsonl").read_bytes()
    assert main(["train", "--resume", str(lost), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert (
        f"checkpoint.npz is missing, so all {CI_EPISODES} episodes in episodes.jsonl would be redone" in err
    )
    assert "--start-over" in err
    assert (lost / "episodes.jsonl").read_bytes() == log  # nothing rewritten
    assert main(["train", "--start-over", "--out", str(tmp_path / "new")]) == 2
    assert "--start-over goes with --resume DIR" in capsys.readouterr().err


def test_a_hand_edited_or_corrupt_config_is_refused_by_eval(sac_run, tmp_path, capsys):
    """Item 8: config.json edited by hand changed what eval measures without a word; a corrupt one
    did not name the file."""
    assert run.read_config(sac_run) and "config_sha256" in checkpoint.read_npz(sac_run / "policy.npz")[1]
    edited = copy_run(sac_run, tmp_path / "edited")
    values = json.loads((edited / run.CONFIG).read_text())
    values["task"]["descent_gain"] = 0.5
    (edited / run.CONFIG).write_text(json.dumps(values))
    assert main(["eval", str(edited)]) == 2
    err = capsys.readouterr().err
    assert f"{str(edited / run.CONFIG)!r} is not the config policy.npz was trained with" in err
    assert main(["plot", str(edited)]) == 2
    assert "was it edited by hand?" in capsys.readouterr().err
    (edited / run.CONFIG).write_text(json.dumps(values)[:40])
    assert main(["eval", str(edited)]) == 2
    assert (
        f"{str(edited / run.CONFIG)!r} is not a valid TrainConfig (JSONDecodeError" in capsys.readouterr().err
    )


def test_temporaries_of_killed_checkpoint_writes_are_removed_on_the_next_start(sac_run, tmp_path):
    """Item 9: killed checkpoint writes left .checkpoint.npz.*.tmp files (2 MB each) forever."""
    folder = copy_run(sac_run, tmp_path / "killed")
    stale = [folder / ".checkpoint.npz.k3j_x9aa.tmp", folder / ".policy.npz.0a1b2c3d.tmp"]
    for path in stale:
        path.write_bytes(b"\0" * 2_000_000)
    run.train(None, folder, resume=True, progress=False)  # already done: nothing to train
    assert not any(p.exists() for p in stale)
    assert not list(folder.glob(".*.tmp"))
    assert (folder / run.CHECKPOINT).is_file() and (folder / run.CONFIG).is_file()
