"""Where a sweep's calls run: in this process, on a pool of spawned local processes, or as Ray
tasks. Each executor submits ``execute`` (what a worker runs) and hands back futures the sweep
waits on; a failure, crash or exception, comes back to the sweep to be reported and resubmitted."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
from typing import Any

from uavland.experiments.progress import PROGRESS_EVERY_S
from uavland.experiments.runs import Schedule, train_seeds


def execute(call, schedule: Schedule, options: dict[str, Any]) -> list[dict[str, Any]]:
    """What a worker runs (a process of the pool or a Ray task): plain dicts in and out."""
    return [r.to_dict() for r in train_seeds(call.algo, call.seeds, schedule, options)]


class InlineExecutor:
    """Runs each call in this process when it is submitted (``workers=1``): no process start-up
    and compilation cost paid again, and a debugger sees the trainer."""

    workers = 1

    def submit(self, call, schedule, options):
        future: cf.Future = cf.Future()
        try:
            future.set_result(execute(call, schedule, options))
        except Exception as err:  # noqa: BLE001 - handed to the sweep like a worker's failure
            future.set_exception(err)
        return future

    def wait(self, futures):
        return futures

    @staticmethod
    def result(future):
        return future.result()

    def restart_if_broken(self):
        pass

    def close(self):
        pass


class LocalExecutor:
    """A pool of spawned worker processes (JAX does not survive fork), one per core by default."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))

    def submit(self, call, schedule, options):
        return self.pool.submit(execute, call, schedule, options)

    def wait(self, futures):
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED, timeout=PROGRESS_EVERY_S)
        return done

    @staticmethod
    def result(future):
        return future.result()

    def restart_if_broken(self):
        if getattr(self.pool, "_broken", False):  # a worker died: the pool takes no more work
            self.pool.shutdown(cancel_futures=True)
            self.pool = cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))

    def close(self):
        self.pool.shutdown(cancel_futures=True)


class RayExecutor:
    """Calls as Ray tasks (one CPU each) on an existing cluster. Ray's own retries are off
    (``max_retries=0``) so that every failure, crash or exception, comes back here to be reported
    and resubmitted."""

    def __init__(self, address: str):
        try:
            import ray
        except ImportError as err:
            raise ImportError("--ray-address needs Ray: pip install 'uavland[ray]'") from err
        self.ray = ray
        if not ray.is_initialized():
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        self.remote = ray.remote(num_cpus=1, max_retries=0)(execute)
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def submit(self, call, schedule, options):
        return self.remote.remote(call, schedule, options)

    def wait(self, futures):
        ready, _ = self.ray.wait(list(futures), num_returns=1, timeout=PROGRESS_EVERY_S)
        return ready

    def result(self, ref):
        return self.ray.get(ref)

    def restart_if_broken(self):
        pass

    def close(self):
        pass  # the cluster is the user's: leave it running; our driver disconnects at exit
