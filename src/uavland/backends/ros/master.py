"""A private rosmaster on a free loopback port, for tests, benchmarks and local training.

ROS 1 nodes find each other through one master. Starting our own, on 127.0.0.1 and a port the
OS picked, keeps several test runs (and a user's own roscore on 11311) from ever meeting.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import xmlrpc.client

#: Seconds to wait for the master to answer after it is started.
START_TIMEOUT = 15.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ros_environment(uri: str, home: str | None = None) -> dict[str, str]:
    """Environment variables that point a ROS 1 process at the master ``uri`` over loopback."""
    env = {"ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1"}
    if home:
        env["ROS_HOME"] = home  # logs go here, not to ~/.ros
    return env


def master_uri() -> str:
    return os.environ.get("ROS_MASTER_URI", "http://localhost:11311/")


class _TimeoutTransport(xmlrpc.client.Transport):
    """XML-RPC over HTTP with a per-connection timeout (no process-wide ``socket`` default, so it is
    safe from a background thread)."""

    def __init__(self, timeout: float):
        super().__init__()
        self.timeout = timeout

    def make_connection(self, host):
        connection = super().make_connection(host)
        connection.timeout = self.timeout
        return connection


def ping_master(uri: str, timeout: float = 0.5) -> str | None:
    """None if the master (or any node's XML-RPC API) at ``uri`` answers within ``timeout``, else
    why not: ``"refused"`` (no process listens: killed) or the error (hung or unreachable)."""
    try:
        code, _, _ = xmlrpc.client.ServerProxy(uri, transport=_TimeoutTransport(timeout)).getPid("/uavland")
    except ConnectionRefusedError:
        return "refused"
    except (OSError, xmlrpc.client.Error) as err:
        return f"{type(err).__name__}: {err}"
    return None if code == 1 else f"getPid returned code {code}"


def live_publishers(uri: str, topic_names, timeout: float = 0.5) -> dict[str, list[str]]:
    """{node: [topics]}: the nodes the master at ``uri`` lists as publishing any of ``topic_names``
    and that still answer (a SIGKILLed node's registration outlives it; it is left out)."""
    proxy = xmlrpc.client.ServerProxy(uri, transport=_TimeoutTransport(timeout))
    _, _, (publishers, _, _) = proxy.getSystemState("/uavland")
    found: dict[str, list[str]] = {}
    for topic, nodes in publishers:
        if topic in topic_names:
            for node in nodes:
                found.setdefault(node, []).append(topic)
    alive = {}
    for node, node_topics in found.items():
        code, _, node_uri = proxy.lookupNode("/uavland", node)
        if code == 1 and ping_master(node_uri, timeout) is None:  # any node's API answers getPid
            alive[node] = sorted(node_topics)
    return alive


def require_master(timeout: float = 2.0) -> None:
    """Raise ``BackendError`` unless the master at ``$ROS_MASTER_URI`` answers within ``timeout``."""
    from uavland.backends.base import BackendError

    uri = os.environ.get("ROS_MASTER_URI", "http://localhost:11311/")
    previous = socket.getdefaulttimeout()
    socket.setdefaulttimeout(timeout)
    try:
        code, _, _ = xmlrpc.client.ServerProxy(uri).getPid("/uavland")
        online = code == 1
    except (OSError, xmlrpc.client.Error):
        online = False
    finally:
        socket.setdefaulttimeout(previous)
    if not online:
        raise BackendError(
            f"no ROS master answers at ROS_MASTER_URI={uri}: start `roscore` (or PX4's launch file) "
            f"first, or point ROS_MASTER_URI at it"
        )


class RosMaster:
    """``with RosMaster() as master:`` runs ``rosmaster --core`` until the block ends.

    ``master.env`` holds the environment for child processes; ``master.apply()`` sets it in this
    process (before ``rospy.init_node``)."""

    def __init__(self, port: int | None = None):
        self.port = port or free_port()
        self.uri = f"http://127.0.0.1:{self.port}/"
        self.home = tempfile.mkdtemp(prefix="uavland-ros-")
        self.env = ros_environment(self.uri, self.home)
        self.process: subprocess.Popen | None = None

    def start(self) -> RosMaster:
        exe = shutil.which("rosmaster")
        if exe is None:
            from uavland.backends.ros import ROS_PACKAGES

            raise FileNotFoundError(
                f"rosmaster not found on PATH: install ROS 1 with scripts/setup.sh or "
                f"`sudo apt-get install {ROS_PACKAGES}`"
            )
        self.process = subprocess.Popen(
            [exe, "--core", "-p", str(self.port), "-w", "2"],
            env={**os.environ, **self.env},
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"rosmaster exited with code {self.process.returncode} (port {self.port})")
            if self.is_up():
                return self
            time.sleep(0.05)
        self.stop()
        raise TimeoutError(f"rosmaster on {self.uri} did not answer within {START_TIMEOUT} s")

    def is_up(self) -> bool:
        try:
            proxy = xmlrpc.client.ServerProxy(self.uri)
            socket.setdefaulttimeout(1.0)
            code, _, _ = proxy.getPid("/uavland")
            return code == 1
        except OSError:
            return False
        finally:
            socket.setdefaulttimeout(None)

    def apply(self) -> None:
        os.environ.update(self.env)

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            stop_process(self.process)
        self.process = None
        shutil.rmtree(self.home, ignore_errors=True)

    def __enter__(self) -> RosMaster:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def stop_process(process: subprocess.Popen, timeout: float = 5.0) -> None:
    """SIGINT (ROS nodes shut down cleanly on it), then SIGKILL if it has not exited in time."""
    if process.poll() is not None:
        return
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout)
