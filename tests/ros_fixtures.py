"""Fixtures for the ROS tests: one private rosmaster per test session, sim-nodes as child processes.

Import from a test module with ``from ros_fixtures import *`` after ``pytest.importorskip``-free
checks: the tests are marked ``ros`` and CI installs ROS. Every wait is bounded; every process
started here is stopped here.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from uavland.backends.ros.master import RosMaster, stop_process

#: Seconds a sim-node may take to come up (importing JAX and compiling the step dominate).
SIM_START_TIMEOUT = 60.0


@pytest.fixture(scope="session")
def ros_master():
    """A rosmaster on a free 127.0.0.1 port; this process's ROS node is started against it."""
    master = RosMaster().start()
    master.apply()
    from uavland.backends.ros.backend import ensure_node

    ensure_node("uavland_test")
    yield master
    import rospy

    rospy.signal_shutdown("tests done")
    master.stop()


def child_jax_env(master: RosMaster) -> dict[str, str]:
    """JAX on the CPU, with a compilation cache shared by this session's child processes: the
    first sim-node compiles the step, the later ones load it (seconds saved per start)."""
    return {
        "JAX_PLATFORMS": "cpu",
        "JAX_COMPILATION_CACHE_DIR": os.path.join(master.home, "jax-cache"),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
        "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0",
    }


class SimNodeProcess:
    """``uavland ros sim-node`` in a child process, started and stopped by the test."""

    def __init__(self, master: RosMaster, namespace: str, clock: str = "lockstep", *extra: str):
        self.master, self.namespace, self.clock, self.extra = master, namespace, clock, extra
        self.process: subprocess.Popen | None = None

    def start(self) -> SimNodeProcess:
        cmd = [sys.executable, "-m", "uavland.cli.main", "ros", "sim-node", "--namespace", self.namespace,
               "--clock", self.clock, *self.extra]  # fmt: skip
        env = {**os.environ, **self.master.env, **child_jax_env(self.master)}
        out = subprocess.PIPE
        self.process = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + SIM_START_TIMEOUT
        lines = []
        os.set_blocking(self.process.stdout.fileno(), False)
        while time.monotonic() < deadline:
            line = self.process.stdout.readline()
            if line:
                lines.append(line)
                if "sim-node ready" in line:
                    return self
            elif self.process.poll() is not None:
                break
            else:
                time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"sim-node did not start within {SIM_START_TIMEOUT} s:\n{''.join(lines)}")

    def kill(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)

    def stop(self) -> None:
        if self.process is not None:
            stop_process(self.process)
            self.process.stdout.close()
            self.process = None

    def __enter__(self) -> SimNodeProcess:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


@pytest.fixture(scope="session")
def lockstep_sim(ros_master):
    """A lockstep sim-node at /uav1/mavros shared by the tests that do not break it."""
    with SimNodeProcess(ros_master, "/uav1/mavros", "lockstep") as sim:
        yield sim
