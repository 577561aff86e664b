"""Corners in parallel: one process per corner where the system can fork, one thread of BLAS in each.

Discovery of one corner is a few seconds of small linear algebra and CasADi calls, most of it in
Python; threads would take turns on the interpreter lock.  :func:`map_corners` runs each corner in a
forked worker process instead, so the telemetry, the fitted model and any term a user loaded from a
file are the parent's, never pickled; only the results travel back.  Where ``fork`` is not a start
method (Windows) or not safe by default (macOS), the corners run one after the other.

OpenBLAS starts a thread per core for every matrix product, and discovery's matrices are small: with
two processes on two cores, that only oversubscribes the cores.  Every corner runs with BLAS limited
to one thread (``threadpoolctl``), serial or not.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Sequence, TypeVar

from threadpoolctl import threadpool_limits

from ..exceptions import TyrefitError

__all__ = ["CornerJobs", "default_workers", "map_corners"]

T = TypeVar("T")

#: the job of each running pool, by key: a forked worker finds its callable here (copied with the parent)
_JOBS: dict[int, Callable[[str], object]] = {}


def can_fork() -> bool:
    """Whether corners can run in forked processes here (Linux: fork is the default and safe)."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def default_workers(n_corners: int) -> int:
    """As many workers as corners, at most one per core the process may use."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(n_corners, cores))


def _run(key: int, corner: str):
    with threadpool_limits(limits=1, user_api="blas"):
        return _JOBS[key](corner)


class CornerJobs:
    """Corners started in forked worker processes at once; :meth:`results` waits for them.

    The workers fork when the jobs start, so they see the parent as it is then: start them before
    the parent starts threads of its own, and the parent may go on working while they run.  With one
    worker (or no fork) nothing starts until :meth:`results`, which runs the corners here, in turn.
    An error of ``fn`` in a worker is raised by :meth:`results` as it was raised there.  When a worker
    dies (killed, out of memory), the corners it did not return are run here, in turn.
    """

    def __init__(self, fn: Callable[[str], T], corners: Sequence[str], workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise TyrefitError(f"workers {workers!r}: give a whole number of at least 1")
        self.fn, self.corners = fn, list(corners)
        self._pool = None
        self._futures: dict[str, object] = {}
        n = min(workers, len(self.corners))
        if n > 1 and can_fork():
            self._key = id(self)
            _JOBS[self._key] = fn
            self._pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork"))
            self._futures = {c: self._pool.submit(_run, self._key, c) for c in self.corners}

    def results(self) -> dict[str, T]:
        """``{corner: fn(corner)}`` in the order of the corners."""
        done: dict[str, T] = {}
        try:
            for c, fut in self._futures.items():
                try:
                    done[c] = fut.result()
                except BrokenProcessPool:
                    break
        finally:
            self.close()
        with threadpool_limits(limits=1, user_api="blas"):
            for c in self.corners:
                if c not in done:
                    done[c] = self.fn(c)
        return {c: done[c] for c in self.corners}

    def close(self) -> None:
        """Stop the workers (a corner still running is waited for, one not started is dropped)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            _JOBS.pop(self._key, None)


def map_corners(fn: Callable[[str], T], corners: Sequence[str], workers: int) -> dict[str, T]:
    """``{corner: fn(corner)}``, ``workers`` corners at a time in forked processes (1: here, in turn);
    see :class:`CornerJobs`."""
    return CornerJobs(fn, corners, workers).results()
