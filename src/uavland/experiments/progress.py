"""The sweep's status line: runs done of all, what is running, elapsed and time left."""

from __future__ import annotations

import sys
import time

import numpy as np

#: Seconds between refreshes of the progress line while nothing finishes.
PROGRESS_EVERY_S = 30.0


class Progress:
    """One status line: runs done of all, what is running, elapsed and an estimate of time left.

    The estimate takes a call to last the median of the calls finished so far: the running ones
    have that less their age left, the queued ones all of it, shared by the workers."""

    def __init__(self, total: int, done: int, workers: int, stream=None):
        stream = stream or sys.stderr
        self.total, self.done, self.workers, self.stream = total, done, workers, stream
        self.start = time.perf_counter()
        self.running: set[str] = set()
        self.started: dict[str, float] = {}  # label -> when its call began
        self.durations: list[float] = []  # seconds of each call finished here
        self.queued = 0
        self.tty = getattr(stream, "isatty", lambda: False)()

    def begin(self, label: str) -> None:
        self.started[label] = time.perf_counter()

    def finish(self, label: str, runs: int) -> None:
        self.durations.append(time.perf_counter() - self.started.pop(label))
        self.done += runs

    def eta(self) -> float | None:
        if not self.durations:
            return None
        call = float(np.median(self.durations))
        now = time.perf_counter()
        running = [max(call - (now - self.started.get(label, now)), 0.0) for label in self.running]
        shared = (sum(running) + call * self.queued) / self.workers
        return max([shared, *running])

    def line(self) -> str:
        eta = self.eta()
        left = "?" if eta is None else clock(eta)
        running = ", ".join(sorted(self.running)) or "-"
        elapsed = clock(time.perf_counter() - self.start)
        queued = f"; {self.queued} call(s) queued" if self.queued else ""
        head = f"[{self.done}/{self.total} runs done] elapsed {elapsed}, left ~{left}"
        return f"{head}; running: {running}{queued}"

    def show(self, event: str = "") -> None:
        if event:
            print(("\r\033[K" if self.tty else "") + event, file=self.stream)
        print(("\r\033[K" if self.tty else "") + self.line(), end="" if self.tty else "\n", file=self.stream)
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            print(file=self.stream)


def clock(seconds: float) -> str:
    """``seconds`` as minutes and seconds, "3m07s"."""
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}m{s:02d}s"
