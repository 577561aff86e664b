"""Helpers of the batch tests: the CLI in process, a real Dask cluster on localhost."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from ..test_cli_fit import run as run_cli  # noqa: F401  (the CLI in process: exit code, stdout, stderr)

BIN = Path(sys.executable).parent
#: how long a scheduler or worker may take to come up [s]
START_TIMEOUT = 60.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """Stop a process and its children (its own session), politely then firmly."""
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)


class Cluster:
    """A real ``dask scheduler`` and ``dask worker`` processes on localhost, each in its own session."""

    def __init__(self, workers: int, log_dir: Path):
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.log_dir = log_dir
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self.n = workers

    def _spawn(self, name: str, args: list[str]) -> subprocess.Popen:
        env = dict(os.environ, PYTHONWARNINGS="ignore")
        with open(self.log_dir / f"{name}.log", "wb") as log:  # the child keeps its own copy
            return subprocess.Popen([str(BIN / "dask"), *args], stdout=log, stderr=subprocess.STDOUT, env=env,
                                    start_new_session=True)

    def __enter__(self) -> "Cluster":
        try:
            self.scheduler = self._spawn("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                                       "--no-dashboard"])
            self._wait_for_port()
            for i in range(self.n):
                self.workers.append(self._spawn(f"worker{i}", ["worker", self.address, "--nthreads", "1",
                                                               "--no-dashboard", "--name", f"w{i}"]))
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _wait_for_port(self) -> None:
        end = time.monotonic() + START_TIMEOUT
        while time.monotonic() < end:
            if self.scheduler.poll() is not None:
                raise RuntimeError(f"the scheduler exited: {(self.log_dir / 'scheduler.log').read_text()}")
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                return
            time.sleep(0.2)
        raise RuntimeError("the scheduler did not open its port")

    def kill_worker(self, i: int) -> None:
        """SIGKILL a worker and its nanny: no goodbye to the scheduler."""
        os.killpg(self.workers[i].pid, signal.SIGKILL)
        self.workers[i].wait(10)

    def __exit__(self, *exc) -> None:
        for p in self.workers:
            _stop(p)
        if self.scheduler is not None:
            _stop(self.scheduler)
