"""ROS's own tools (Debian's rostopic, rosservice, rosmsg) find mavros_msgs after `uavland ros env`.

The tools run on the system Python and look a type up as ROS does: the Python module
``mavros_msgs.msg`` / ``mavros_msgs.srv`` on PYTHONPATH, the catkin package on ROS_PACKAGE_PATH.
Each test runs the tool as a user would, in a shell that evaluated ``uavland ros env``, against a
sim-node on a private rosmaster.
"""

import os
import shlex
import subprocess
import sys

import pytest
from ros_fixtures import SimNodeProcess

pytestmark = pytest.mark.ros
pytest_plugins = ["ros_fixtures"]  # the ros_master fixture

#: Seconds one tool invocation may take (a Python start and one latched message or service call).
TOOL_TIMEOUT = 60.0
#: A real MAVROS's sums (tests/test_ros_msgs.py holds all eight).
MAVROS_MD5 = {"mavros_msgs/State": "65cd0a9fff993b062b91e354554ec7e9",
              "mavros_msgs/PositionTarget": "dedb0081aaf8cb20209737746bb49117"}  # fmt: skip


@pytest.fixture(scope="module")
def sim(ros_master):
    """A realtime sim-node at /mavros; its state topic is latched, so `rostopic echo -n 1` gets it at once."""
    with SimNodeProcess(ros_master, "/mavros", "realtime") as node:
        yield node


@pytest.fixture(scope="module")
def ros_shell(ros_master, tmp_path_factory):
    """Run a command line in bash after evaluating what ``uavland ros env`` printed, against the test
    master (the command runs once: it starts Python and generates the modules)."""
    python_dir = tmp_path_factory.mktemp("ros-python")
    command = [sys.executable, "-m", "uavland.cli.main", "ros", "env", "--python-dir", str(python_dir)]
    printed = subprocess.run(command, capture_output=True, text=True, timeout=TOOL_TIMEOUT, check=True).stdout
    # the tools' own environment: the master's, without the venv's PYTHONPATH, if any
    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, **ros_master.env}

    def run(command: str) -> subprocess.CompletedProcess:
        script = f"set -e; eval {shlex.quote(printed)}; {command}"
        return subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True,
                              timeout=TOOL_TIMEOUT)  # fmt: skip

    return run


def test_env_prints_exports_that_put_the_package_on_the_paths(ros_shell):
    done = ros_shell('echo "$ROS_PACKAGE_PATH"; echo "$PYTHONPATH"; /usr/bin/python3 -c "import rospkg, '
                     'mavros_msgs.msg, mavros_msgs.srv; print(rospkg.RosPack().get_path(\'mavros_msgs\'), '
                     'mavros_msgs.__file__)"')  # fmt: skip
    assert done.returncode == 0, done.stderr
    package_path, python_path, found, module = done.stdout.split()
    assert found == os.path.join(package_path.split(":")[0], "mavros_msgs")
    assert module.startswith(python_path.split(":")[0])


@pytest.mark.parametrize("type_name", sorted(MAVROS_MD5))
def test_rosmsg_reads_the_package_with_mavros_sums(ros_shell, type_name):
    done = ros_shell(f"rosmsg md5 {type_name}")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == MAVROS_MD5[type_name]


def test_rostopic_echo_state(ros_shell, sim):
    done = ros_shell("rostopic echo -n 1 /mavros/state")
    assert done.returncode == 0, done.stderr
    assert "connected: True" in done.stdout and "armed: False" in done.stdout
    assert 'mode: "AUTO.LOITER"' in done.stdout  # the sim-node's vehicle starts on the ground in Hold
    done = ros_shell("rostopic type /mavros/state; rostopic info /mavros/state")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == "mavros_msgs/State"


def test_rosservice_call_set_mode_and_arming(ros_shell, sim):
    land = "\"{base_mode: 0, custom_mode: 'AUTO.LAND'}\""
    done = ros_shell(f"rosservice type /mavros/set_mode; rosservice call /mavros/set_mode {land}")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["mavros_msgs/SetMode", "mode_sent:", "True"]
    done = ros_shell("rostopic echo -n 1 /mavros/state")
    assert 'mode: "AUTO.LAND"' in done.stdout, done.stdout + done.stderr
    # an unknown mode is not sent: MAVROS replies mode_sent false
    done = ros_shell("rosservice call /mavros/set_mode \"{custom_mode: 'NO_SUCH_MODE'}\"")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["mode_sent:", "False"]
    done = ros_shell("rosservice call /mavros/set_mode \"{custom_mode: 'AUTO.LOITER'}\"; "
                     "rosservice call /mavros/cmd/arming 'value: true'; "
                     "rostopic echo -n 1 /mavros/state")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[:6] == ["mode_sent:", "True", "success:", "True", "result:", "0"]
    assert "armed: True" in done.stdout
    done = ros_shell("rosservice call /mavros/cmd/arming 'value: false'")  # on the ground: allowed
    assert done.returncode == 0 and done.stdout.split() == ["success:", "True", "result:", "0"], done.stderr


def test_setup_script_installs_the_packages_the_plug_names():
    """scripts/setup.sh's ROS_PACKAGES and uavland.backends.ros.ROS_PACKAGES (named in error messages)
    agree."""
    import re
    from pathlib import Path

    from uavland.backends.ros import ROS_PACKAGES

    setup = (Path(__file__).parents[1] / "scripts" / "setup.sh").read_text()
    listed = re.search(r"^ROS_PACKAGES=\(([^)]*)\)", setup, re.M).group(1).split()
    assert listed == ROS_PACKAGES.split()
    assert {"python3-rostopic", "python3-rosservice"} <= set(listed)
