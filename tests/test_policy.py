"""The deployment policy (issue 3): numpy only, one observation or a batch, clear errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import uavland
from uavland.policy import Policy, load_policy

POLICY_FILE = Path(uavland.__file__).parent / "policy.py"


def tiny_policy() -> Policy:
    rng = np.random.default_rng(0)
    layers = [(rng.normal(size=(6, 8)), rng.normal(size=8)), (rng.normal(size=(8, 2)), rng.normal(size=2))]
    return Policy(layers, {"format": "uavland-policy-1", "algo": "td3"})


def test_policy_maps_one_observation_or_a_batch_to_actions_in_range():
    policy = tiny_policy()
    obs = np.random.default_rng(1).uniform(-3, 3, (10, 6))
    batch = policy(obs)
    assert batch.shape == (10, 2) and batch.dtype == np.float32 and np.all(np.abs(batch) <= 1)
    np.testing.assert_allclose(policy(obs[3]), batch[3], atol=1e-7)
    w0, b0 = policy.layers[0]
    w1, b1 = policy.layers[1]
    np.testing.assert_allclose(batch, np.tanh(np.maximum(obs @ w0 + b0, 0) @ w1 + b1), atol=1e-5)
    with pytest.raises(ValueError, match=r"shape \(6,\) or \(n, 6\)"):
        policy(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        policy(np.full(6, np.nan))


def test_policy_file_round_trip_and_errors(tmp_path):
    from uavland.agents import checkpoint

    policy = tiny_policy()
    checkpoint.atomic_write_bytes(tmp_path / "policy.npz", checkpoint.npz_bytes(policy.arrays(), policy.meta))
    loaded = load_policy(tmp_path)
    obs = np.ones((3, 6), np.float32)
    np.testing.assert_array_equal(loaded(obs), policy(obs))
    with pytest.raises(FileNotFoundError, match="no policy at"):
        load_policy(tmp_path / "nothing")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="corrupt or not a uavland policy"):
        load_policy(tmp_path / "bad.npz")


def test_policy_module_runs_without_jax(tmp_path):
    # The file alone, on a machine where importing jax fails (a drone's companion computer).
    from uavland.agents import checkpoint

    policy = tiny_policy()
    checkpoint.atomic_write_bytes(tmp_path / "policy.npz", checkpoint.npz_bytes(policy.arrays(), policy.meta))
    script = (
        "import sys, importlib.util, numpy as np\n"
        "sys.modules['jax'] = None\n"  # any `import jax` now raises ImportError
        f"spec = importlib.util.spec_from_file_location('policy', {str(POLICY_FILE)!r})\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        f"print(m.load_policy({str(tmp_path)!r})(np.ones(6)).tolist())\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    np.testing.assert_allclose(json.loads(out.stdout), policy(np.ones(6)), atol=1e-7)
