"""What a new user meets first: ``uavland --version`` and whether ``train`` writes TensorBoard logs."""

import subprocess
import sys
from importlib import metadata

import pytest

from uavland.agents.run_log import RunLogger


def test_version_flag_prints_the_installed_version():
    out = subprocess.run([sys.executable, "-m", "uavland.cli.main", "--version"],
                         capture_output=True, text=True, timeout=120, check=True)  # fmt: skip
    assert out.stdout.strip() == f"uavland {metadata.version('uavland')}"


def test_package_version_is_pyprojects():
    import uavland

    assert uavland.__version__ == metadata.version("uavland")


def test_train_logs_write_tensorboard_events(tmp_path):
    pytest.importorskip("tensorboardX", reason="scripts/setup.sh installs the tensorboard extra")
    logger = RunLogger(tmp_path)
    logger.log([{"episode": 1, "episode_return": -3.0, "landed": True, "red_zone": False, "length": 30,
                 "touchdown_speed": 0.1, "distance_to_center": 0.5}], [], [])  # fmt: skip
    logger.tb.flush()
    assert list((tmp_path / "tb").glob("events.out.tfevents.*"))


def test_without_tensorboardx_train_says_it_writes_no_tb(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "tensorboardX", None)  # import fails as if not installed
    logger = RunLogger(tmp_path)
    assert logger.tb is None and not (tmp_path / "tb").exists()
    err = capsys.readouterr().err
    assert "no TensorBoard logs" in err and "tensorboardX is not installed" in err and "[tensorboard]" in err


def test_training_on_the_embedded_simulator_imports_no_ros():
    """``uavland train`` asks ``uavland.backends.ros.training`` which backends train through a vehicle;
    that imports no ROS (rospy comes only with a ``RosBackend``)."""
    code = (
        "import sys; from uavland.cli import agent_commands; from uavland.backends.ros import training; "
        "assert not [m for m in sys.modules if m.split('.')[0] in ('rospy', 'genpy', 'rosgraph')]"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
