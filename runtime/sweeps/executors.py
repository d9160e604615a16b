"""Where chunks run: in this process, on local worker processes, or on a Dask cluster.

Every executor maps one function over tasks and yields ``(index, result)`` as tasks finish, so
the results do not depend on where or in which order they ran. The local pool survives a
killed worker: the tasks that were in flight are given to a new pool (at most
``MAX_POOL_RESTARTS`` times). Its workers end when the process that started them dies (no
orphans after ``kill -9``) and leave Ctrl-C to it. Dask reschedules the tasks of a lost
worker itself; the workers of a ``LocalCluster`` end with the process that started it, and a
remote scheduler drops the tasks of a client that is gone.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from ...modelgen.errors import InputError

MAX_POOL_RESTARTS = 5
WATCH_PARENT_S = 0.5
PR_SET_PDEATHSIG = 1


class WorkerLost(RuntimeError):
    """Worker processes kept dying: the tasks in flight could not finish."""


def watch_parent(main_pid: int) -> None:
    """In a worker: end with the main process, and leave Ctrl-C to it.

    A worker's parent is the fork server, which lives while any process it forked holds its
    lifeline (every worker does); so the worker watches the main process itself, and the
    kernel kills it when its parent goes (Linux).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass

    def alive() -> bool:
        try:
            os.kill(main_pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # a process of another user took the pid: ours is gone
            return False
        return True

    def watch():
        while alive():
            time.sleep(WATCH_PARENT_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="vbigen-parent-watch").start()


def _start_worker(main_pid: int, initializer: Callable | None, initargs: tuple) -> None:
    watch_parent(main_pid)
    if initializer is not None:
        initializer(*initargs)


class InProcess:
    """Runs every task here, in order."""

    workers = 1

    def map(self, function: Callable, tasks: list) -> Iterator[tuple[int, object]]:
        for index, task in enumerate(tasks):
            yield index, function(task)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


PRELOAD = ["vbigen.runtime.simulate", "vbigen.runtime.batched", "vbigen.runtime.sweeps.engine"]
"""Modules the fork server imports once, so that every worker starts with them loaded."""


class LocalPool:
    """``workers`` worker processes forked from a fork server (a clean process started once,
    ``PRELOAD`` imported), not from this process and its threads."""

    def __init__(self, workers: int, initializer: Callable | None = None, initargs: tuple = ()):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError("--workers", workers, "an integer ≥ 1 (worker processes)")
        self.workers, self.initializer, self.initargs = workers, initializer, initargs
        self.pool: ProcessPoolExecutor | None = None

    def _new_pool(self) -> ProcessPoolExecutor:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=context,
                                   initializer=_start_worker,
                                   initargs=(os.getpid(), self.initializer, self.initargs))

    def map(self, function: Callable, tasks: list) -> Iterator[tuple[int, object]]:
        pending = dict(enumerate(tasks))
        restarts = 0
        while pending:
            self.pool = self.pool or self._new_pool()
            futures = {self.pool.submit(function, task): index for index, task in
                       pending.items()}
            try:
                while futures:
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for future in done:
                        index = futures.pop(future)
                        result = future.result()
                        del pending[index]
                        yield index, result
            except BrokenProcessPool as error:  # a worker was killed: the rest run again
                self._stop()
                restarts += 1
                if restarts > MAX_POOL_RESTARTS:
                    raise WorkerLost(f"worker processes died {restarts} times; {len(pending)} "
                                     "tasks did not finish") from error

    def _stop(self) -> None:
        """End the workers now; what they were running is lost, not half written (only the
        main process writes files)."""
        pool, self.pool = self.pool, None
        if pool is None:
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None and self.pool is not None:
            self.pool.shutdown(wait=True)
            self.pool = None
        self._stop()


QUIET_WORKERS = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.system-monitor.gil.enabled": False,
                 "distributed.nanny.pre-spawn-environ": {
                     "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}}
"""Local workers as fast as the pool's: without their own sampling (a stack profile every
10 ms, the GIL every 1 ms), and with glibc's own memory thresholds (Dask's
MALLOC_TRIM_THRESHOLD_ fixes them, so that every NumPy temporary of a step above 128 KiB is
mapped and faulted in afresh: ten times the page faults)."""


class DaskCluster:
    """Tasks on a Dask cluster: a ``LocalCluster`` of ``local`` single-threaded worker
    processes on loopback, or the scheduler at ``address`` (its workers need vbigen)."""

    def __init__(self, *, local: int | None = None, address: str | None = None):
        if (local is None) == (address is None):
            raise InputError("--dask-local", local, "either --dask-local N or --scheduler "
                             "ADDRESS")
        if local is not None and (isinstance(local, bool) or not isinstance(local, int)
                                  or local < 1):
            raise InputError("--dask-local", local, "an integer ≥ 1 (worker processes)")
        self.local, self.address = local, address
        self.cluster = self.client = None

    @property
    def workers(self) -> int:
        if self.client is None:
            return self.local or 1
        return max(1, len(self.client.scheduler_info()["workers"]))

    def __enter__(self):
        import dask
        from distributed import Client, LocalCluster

        if self.local is not None:
            with dask.config.set(QUIET_WORKERS):
                self.cluster = LocalCluster(n_workers=self.local, threads_per_worker=1,
                                            processes=True, host="127.0.0.1",
                                            dashboard_address=None, silence_logs=50)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(self.address, timeout=10)
            except (OSError, TimeoutError, ValueError) as error:
                raise InputError("--scheduler", self.address, f"the address of a running "
                                 f"Dask scheduler ({error})") from error
        return self

    def map(self, function: Callable, tasks: list) -> Iterator[tuple[int, object]]:
        from distributed import as_completed

        futures = {self.client.submit(function, task, pure=False): index
                   for index, task in enumerate(tasks)}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        finally:
            self.client.cancel(list(futures))

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()



def executor_named(*, workers: int | None = None, dask_local: int | None = None,
                   scheduler: str | None = None):
    """The executor of the command-line options: ``--workers N`` (default: every core; 1
    runs in this process), ``--dask-local N`` or ``--scheduler ADDRESS``."""
    if dask_local is not None or scheduler is not None:
        return DaskCluster(local=dask_local, address=scheduler)
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
            else os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError("--workers", workers, "an integer ≥ 1 (worker processes)")
    return InProcess() if workers == 1 else LocalPool(workers)
