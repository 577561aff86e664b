"""The Dask client every distributed command uses: an existing scheduler, or a local cluster.

``tyrefit batch`` (one task per recording) and ``tyrefit strategy`` (one task per stint) both call
:func:`open_client`: with a ``tcp://host:port`` address it connects (and, given a worker count,
waits until that many workers have joined); without one it starts a ``LocalCluster`` of
single-threaded worker processes, one per core unless told otherwise.
"""

from __future__ import annotations

import logging
import os

from ..exceptions import TyrefitError

__all__ = ["open_client", "CONNECT_TIMEOUT", "WAIT_FOR_WORKERS_S"]

#: how long to try to reach a ``--scheduler``
CONNECT_TIMEOUT = "10s"
#: how long to wait for the workers a ``--workers`` count asks of an existing scheduler
WAIT_FOR_WORKERS_S = 120.0


def open_client(scheduler: str | None, workers: int | None, processes: bool):
    """A Dask client (and the LocalCluster it owns, or None) for ``scheduler`` or a local cluster."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise TyrefitError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc}); start it with "
                               "`dask scheduler` and give its tcp://HOST:PORT address") from None
        if workers:
            try:
                client.wait_for_workers(workers, timeout=WAIT_FOR_WORKERS_S)
            except TimeoutError:
                client.close()
                raise TyrefitError(f"--workers {workers}: fewer workers joined {scheduler} within "
                                   f"{WAIT_FOR_WORKERS_S:.0f} s") from None
        return client, None
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise TyrefitError("--workers: give at least 1")
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster
