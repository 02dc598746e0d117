"""The whole session compiles through JAX's persistent compilation cache, as the commands do.

``uavland.cli.main.main`` turns the cache on (``enable_compilation_cache``: $UAVLAND_JAX_CACHE,
else ~/.cache/uavland/jax; "off" disables it), and JAX's config is process-wide: before this file,
every test after the first one that called ``main`` used it and the tests before it did not, so a
test's time depended on the order the suite ran in. Turned on here, at the start, every program
that takes a second or more to compile is compiled once per machine (once per session where the
cache starts empty, e.g. a fresh CI runner: point $UAVLAND_JAX_CACHE at a folder the CI keeps).
The cache holds XLA's executables keyed on the program and its flags: what runs is what the
compiler would have produced again, so no result changes.
"""

from __future__ import annotations

import os

#: Under the README's ``-n 2`` each pytest-xdist worker keeps its own share of the cores (one each
#: on a 2-core machine), set before JAX starts its thread pools: two processes that each spread
#: XLA's threads over both cores slowed each other's tests about 2x, while one XLA process on one
#: core ran a training block in 0.11 s against 0.19 s on two (the same bits: XLA sizes its pools
#: from the affinity; children such as the sim-nodes inherit it).
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")  # "gw0", "gw1", ...
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _WORKER.startswith("gw") and _WORKERS > 1 and hasattr(os, "sched_setaffinity"):
    _cores = sorted(os.sched_getaffinity(0))
    _share = _cores[int(_WORKER[2:]) % _WORKERS :: _WORKERS]
    if _share:
        os.sched_setaffinity(0, _share)

from uavland.cli.main import enable_compilation_cache  # noqa: E402 - after the affinity

enable_compilation_cache()


#: The README's command runs the files in two processes (``-n 2 --dist loadfile``), each file whole
#: in one of them, handed out in collection order. The longest go first, so that the short ones
#: fill in at the end and the two processes finish together, alternating the compile-bound files
#: with the ROS and MAVLink ones (real time: they mostly wait), so that those overlap the others.
#: Seconds in one process from an empty compilation cache at dc314bc: 99, 61, 96, 72, 77, 52, 71,
#: 45 (of 767 for all the files).
LONGEST_FIRST = (
    "test_realism.py",
    "test_ros_node.py",
    "test_agents.py",
    "test_mavlink.py",
    "test_agents_run.py",
    "test_ros_faults.py",
    "test_moving.py",
    "test_mujoco.py",
)


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest as collected
