"""The independent pieces of a search (grid chunks, brackets) on every core: worker processes
forked from this one, so that they hold the case as it is in memory (a vehicle model holds its
generated module, which does not pickle); where there is one core or no fork, here."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

from ..sweeps.executors import watch_parent

_shared = None  # what ``Workers`` shares with its processes, set before they fork


def _run(task):
    function, argument = task
    return function(_shared, argument)


def available_cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


def deal(items: list, count: int) -> list[list]:
    """Items, best first, as the shares of ``count`` workers: the best alone on the first, which
    refines it furthest, the others in turn on the rest (one worker: all of them)."""
    if count == 1 or len(items) < 2:
        return [list(items)]
    rest = min(count - 1, len(items) - 1)
    return [list(items[:1])] + [list(items[1 + k::rest]) for k in range(rest)]


class Workers:
    """``map(function, arguments)`` = [function(shared, a) for a in arguments], in order, on up
    to ``count`` processes (default: every core; one, here, where processes cannot fork). Use
    it as a context manager."""

    def __init__(self, shared, count: int | None = None):
        self.shared = shared
        forks = ("fork" in multiprocessing.get_all_start_methods()
                 and not multiprocessing.current_process().daemon)  # a daemon has no children
        self.count = (available_cores() if count is None else count) if forks else 1
        self.pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> Workers:
        global _shared
        _shared = self.shared
        if self.count > 1:
            self.pool = ProcessPoolExecutor(self.count, multiprocessing.get_context("fork"),
                                            initializer=watch_parent, initargs=(os.getpid(),))
        return self

    def map(self, function: Callable, arguments: list) -> list:
        if self.pool is None or len(arguments) < 2:
            return [function(self.shared, a) for a in arguments]
        return list(self.pool.map(_run, [(function, a) for a in arguments]))

    def __exit__(self, kind, value, traceback) -> None:
        global _shared
        _shared = None
        if self.pool is None:
            return
        processes = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=kind is None, cancel_futures=True)
        if kind is not None:  # interrupted or failed: what the workers run is not needed
            for process in processes:
                process.terminate()
