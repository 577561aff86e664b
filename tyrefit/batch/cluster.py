"""The Dask client every distributed command uses: an existing scheduler, or a local cluster.

``tyrefit batch`` (one task per recording) and ``tyrefit strategy`` (one task per stint) both call
:func:`open_client`: with a ``tcp://host:port`` address it connects (and, given a worker count,
waits until that many workers have joined); without one it starts a ``LocalCluster`` of
single-threaded worker processes, one per core unless told otherwise.

A scheduler is trusted code execution: the client unpickles the results its workers send, and the
workers run what any client submits.  A ``tcp://`` scheduler is plain and unauthenticated, for a
network you trust; elsewhere use ``tls://host:port`` with certificates (:class:`TlsFiles`,
``--tls-ca/--tls-cert/--tls-key``), which the client passes as Dask's ``Security``
(docs/scale.md).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import TyrefitError
from ..extras import require

__all__ = ["open_client", "check_tls", "require_batch", "CONNECT_TIMEOUT", "TlsFiles", "WAIT_FOR_WORKERS_S"]


@dataclass(frozen=True)
class TlsFiles:
    """The PEM files a client shows a ``tls://`` scheduler: the certificate authority that signed the
    scheduler's certificate, this client's certificate, and its key (None: in the certificate file)."""

    ca: str
    cert: str
    key: str | None = None

    @classmethod
    def from_options(cls, ca: str | None, cert: str | None, key: str | None) -> "TlsFiles | None":
        """The files of ``--tls-ca``, ``--tls-cert`` and ``--tls-key`` (None when none is given), checked to exist."""
        if ca is None and cert is None and key is None:
            return None
        if ca is None or cert is None:
            raise TyrefitError("--tls-ca and --tls-cert go together: the certificate authority and this client's "
                               "certificate (and --tls-key unless the certificate file holds the key)")
        for option, file in (("--tls-ca", ca), ("--tls-cert", cert), ("--tls-key", key)):
            if file is not None and not Path(file).is_file():
                raise TyrefitError(f"{option} {file}: no such file; give a PEM file")
        return cls(str(ca), str(cert), None if key is None else str(key))

    def security(self):
        """Dask's ``Security`` for a client with these files, encryption required."""
        Security = require("batch", "distributed").Security
        return Security(tls_ca_file=self.ca, tls_client_cert=self.cert, tls_client_key=self.key,
                        require_encryption=True)


def check_tls(scheduler: str | None, tls: TlsFiles | None) -> None:
    """:class:`TyrefitError` unless the certificates fit ``scheduler`` (commands call it before any work)."""
    if tls is not None and not scheduler:
        raise TyrefitError("--tls-ca/--tls-cert/--tls-key are for a --scheduler tls://HOST:PORT; a local cluster "
                           "listens on this machine only and needs none")
    if tls is not None and not scheduler.startswith("tls://"):
        raise TyrefitError(f"--scheduler {scheduler}: with TLS certificates give the scheduler's tls:// address "
                           "(a tcp:// scheduler is plain and unauthenticated)")
    if tls is None and scheduler and scheduler.startswith("tls://"):
        dask = require("batch", "dask")
        if not dask.config.get("distributed.comm.tls.ca-file", None):
            raise TyrefitError(f"--scheduler {scheduler}: a TLS scheduler needs certificates: give --tls-ca, "
                               "--tls-cert and --tls-key (or set distributed.comm.tls in the Dask configuration)")

#: how long to try to reach a ``--scheduler``
CONNECT_TIMEOUT = "10s"
#: how long to wait for the workers a ``--workers`` count asks of an existing scheduler
WAIT_FOR_WORKERS_S = 120.0


def require_batch():
    """``distributed`` (and pyarrow, which writes the results table) or the message naming ``tyrefit[batch]``."""
    distributed = require("batch", "distributed")
    require("batch", "pyarrow", what="writing the results table (parquet)")
    return distributed


def open_client(scheduler: str | None, workers: int | None, processes: bool, tls: TlsFiles | None = None):
    """A Dask client (and the LocalCluster it owns, or None) for ``scheduler`` or a local cluster.

    ``tls``: the certificates for a ``tls://`` scheduler (without them, Dask's configuration)."""
    distributed = require_batch()
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    check_tls(scheduler, tls)
    security = tls.security() if tls is not None else None  # None: the Dask configuration's
    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT, security=security)
        except (OSError, TimeoutError) as exc:
            hint = ("; check that the certificates are the scheduler's (--tls-ca signed its certificate)"
                    if scheduler.startswith("tls://") else "")
            raise TyrefitError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc}); start it with "
                               f"`dask scheduler` and give its tcp://HOST:PORT or tls://HOST:PORT address{hint}"
                               ) from None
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
