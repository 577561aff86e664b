"""Run a batch on Dask: one task per recording, results gathered into one table, resumable.

:func:`run_batch` expands the inputs, hashes them, skips those the folder's manifest already holds
with the same hash and options, and submits one :func:`~tyrefit.batch.task.fit_recording` task per
remaining recording to a ``dask.distributed`` cluster: an existing one (``scheduler``) or a
``LocalCluster`` of one single-threaded worker process per core.  As tasks finish, their parameter
YAML goes to ``DIR/params/`` and the manifest is rewritten; at the end ``DIR/results.parquet`` and
``DIR/results.csv`` hold every recording's rows.  Every file is written atomically.

A task that raises (a bug) or whose workers keep dying (Dask retries it on another worker, then
gives up with ``KilledWorker``) becomes a failed row: the batch always finishes.
"""

from __future__ import annotations

import io
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..extras import require
from ..io.loader import sha256_of
from ..outputs import atomic_write_bytes, atomic_write_text, check_outputs, output_folder
from .cluster import TlsFiles, check_tls, open_client, require_batch
from .inputs import MANIFEST, collect_inputs, load_manifest, manifest_text, options_key, params_names, reusable
from .task import PARAMETERS, TaskOptions, fit_recording

RESULTS = ("results.parquet", "results.csv")
PARAMS_DIR = "params"
#: the table's leading columns, in this order (metadata columns follow, then the rest by name)
COLUMNS = ["path", "recording", "corner", "status", "error", *[c for p in PARAMETERS for c in (p, f"{p}_stderr")],
           "rmse_C", "converged", "carcass0_C", "verdict", "top_candidate", "top_candidate_p", "laps_used", "n_laps",
           "track", "date", "car", "session", "compound", "ambient_temp_C", "ambient_temp_from", "track_temp_C",
           "track_temp_from", "sha256", "params_file", "n_warnings", "fit_message", "seconds"]
#: seconds between manifest rewrites while tasks finish (and once at the end)
MANIFEST_EVERY_S = 1.0


@dataclass(frozen=True)
class BatchResult:
    """A finished batch: its rows (one per recording x corner, one per failed recording) and counts."""

    folder: str
    rows: list[dict]
    recordings: int
    fitted: int
    resumed: int
    failed: int
    seconds: float
    scheduler: str
    workers: int
    #: per worker process (pid): the peak resident memory its tasks reported [MB]
    peak_rss_mb: dict[int, float] = field(default_factory=dict)
    #: the entries of the inputs not read, each ``{"path", "why"}`` (:func:`~tyrefit.batch.inputs.collect_inputs`)
    skipped: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        failed = sorted({r["path"]: r["error"] for r in self.rows if r.get("status") == "failed"}.items())
        return {"folder": self.folder, "recordings": self.recordings, "fitted": self.fitted,
                "resumed": self.resumed, "failed": self.failed, "seconds": self.seconds,
                "scheduler": self.scheduler, "workers": self.workers,
                "peak_rss_mb": {str(k): v for k, v in self.peak_rss_mb.items()},
                "results": [str(Path(self.folder) / n) for n in RESULTS],
                "failures": [{"path": p, "error": e} for p, e in failed],
                "skipped": [dict(s) for s in self.skipped],
                "rows": list(self.rows)}


def _error_row(path: str, sha: str, message: str) -> dict:
    return {"path": path, "recording": Path(path).name, "sha256": sha, "corner": None, "status": "failed",
            "error": message}


def _table(rows: list[dict]):
    import pandas as pd

    df = pd.DataFrame(rows)
    for c in COLUMNS:
        if c not in df.columns:
            df[c] = None
    rest = sorted(c for c in df.columns if c not in COLUMNS)
    return df[COLUMNS + rest]


def write_table(rows: list[dict], folder: Path) -> None:
    """``results.parquet`` and ``results.csv`` in ``folder``, each written atomically."""
    df = _table(rows)
    require("batch", "pyarrow", what="writing the results table (parquet)")
    buf = io.BytesIO()
    df.to_parquet(buf, engine="pyarrow", index=False)
    atomic_write_bytes(folder / RESULTS[0], buf.getvalue())
    atomic_write_text(folder / RESULTS[1], df.to_csv(index=False))


def run_batch(inputs: list[str], folder: str | os.PathLike, *, options: TaskOptions | None = None,
              scheduler: str | None = None, workers: int | None = None, processes: bool = True,
              progress: Callable[[dict], None] | None = None, tls: TlsFiles | None = None) -> BatchResult:
    """Fit every recording of ``inputs`` (files, folders, patterns) into ``folder`` (see the module doc).

    ``scheduler``: a Dask scheduler address (``tcp://host:8786``, or ``tls://host:8786`` with the
    certificates ``tls``: :class:`~tyrefit.batch.cluster.TlsFiles`); None starts a ``LocalCluster`` of
    ``workers`` processes (default one per core; ``processes=False`` keeps them as threads of this
    process; a script that starts worker processes needs the ``if __name__ == "__main__":`` guard, since
    they are spawned).  ``progress`` is called with ``{"done", "failed", "running", "total"}`` as tasks
    finish.
    """
    t0 = time.perf_counter()
    require_batch()
    options = options or TaskOptions()
    check_tls(scheduler, tls)
    out = Path(folder)
    files, skipped = collect_inputs(inputs, own=[out / name for name in RESULTS])
    check_outputs([*map(str, files), options.channel_map, options.car], folders={"-o": (out, [*RESULTS, MANIFEST])})
    if options.car is not None:  # checked once here (a bad car file is one clear error, not a failed row each)
        from dataclasses import replace

        from ..vehicle.carfile import load_car

        load_car(options.car)
        options = replace(options, car=str(Path(options.car).resolve()), car_sha256=sha256_of(Path(options.car)))
    if options.channel_map is not None:  # a map that does not load is one clear error, before any worker starts
        from ..io.channel_map import resolve_channel_map

        resolve_channel_map(options.channel_map)
    out = output_folder(out, "-o")
    manifest = load_manifest(out)
    shas = [sha256_of(f) for f in files]
    names = params_names(files, shas)
    check_outputs([*map(str, files), options.channel_map, options.car], folders={"-o": (out / PARAMS_DIR, names)})
    params_dir = output_folder(out / PARAMS_DIR, "-o")
    key = options_key(options)
    paths = [str(f.resolve()) for f in files]
    todo = [i for i, p in enumerate(paths) if not reusable(manifest.get(p), shas[i], key, params_dir / names[i])]
    resumed = len(files) - len(todo)
    peaks: dict[int, float] = {}
    counts = {"done": resumed, "failed": 0, "running": 0, "total": len(files)}
    if progress:
        progress(dict(counts))
    address, n_workers = scheduler or "local", 0
    if todo:
        client, cluster = open_client(scheduler, workers, processes, tls)
        try:
            address = client.scheduler.address
            n_workers = len(client.nthreads())
            futures = {client.submit(fit_recording, paths[i], shas[i], options, pure=False,
                                     key=f"tyrefit-batch-{i}-{shas[i][:12]}"): i for i in todo}
            _gather(client, futures, paths, shas, names, key, manifest, out, params_dir, counts, peaks, progress)
        finally:  # what has finished is kept, also when the batch is interrupted
            atomic_write_text(out / MANIFEST, manifest_text(manifest))
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        atomic_write_text(out / MANIFEST, manifest_text(manifest))
    rows = [dict(r) for p in paths for r in manifest[p]["rows"]]
    write_table(rows, out)
    failed = sum(1 for p in paths if manifest[p]["status"] == "failed")
    return BatchResult(str(out), rows, len(files), len(todo), resumed, failed, time.perf_counter() - t0,
                       address, n_workers, peaks, skipped)


def _gather(client, futures: dict, paths, shas, names, key, manifest, out: Path, params_dir: Path, counts: dict,
            peaks: dict, progress) -> None:
    """Collect finished tasks as they come: write each parameter file, record it in the manifest."""
    wait = require("batch", "distributed").wait

    pending = set(futures)
    last_write = time.monotonic()
    while pending:
        try:
            done, pending = wait(list(pending), timeout=None if progress is None else 0.5,
                                 return_when="FIRST_COMPLETED")
        except TimeoutError:  # nothing finished in the interval: refresh the progress only
            done = set()
        for fut in done:
            i = futures[fut]
            entry = _entry(fut, paths[i], shas[i], names[i], key, params_dir, out)
            manifest[paths[i]] = entry
            counts["failed" if entry["status"] == "failed" else "done"] += 1
            if entry.get("peak_rss_mb") is not None:
                pid = entry["worker_pid"]
                peaks[pid] = max(peaks.get(pid, 0.0), entry["peak_rss_mb"])
            fut.release()
        if done and time.monotonic() - last_write > MANIFEST_EVERY_S:
            atomic_write_text(out / MANIFEST, manifest_text(manifest))
            last_write = time.monotonic()
        if progress:
            threads = client.nthreads()
            counts["running"] = min(len(pending), sum(min(len(keys), threads.get(w, 1))
                                                      for w, keys in client.processing().items()))
            progress(dict(counts))


def _entry(fut, path: str, sha: str, name: str, key: str, params_dir: Path, out: Path) -> dict:
    """The manifest entry of a finished task: its rows (with the parameter file written) or its error."""
    if fut.status != "finished":
        exc = fut.exception()
        why = (f"the workers running it died ({exc})" if type(exc).__name__ == "KilledWorker"
               else f"internal error (a bug in tyrefit): {type(exc).__name__}: {exc}")
        return {"sha256": sha, "options_key": key, "status": "failed", "rows": [_error_row(path, sha, why)]}
    res = fut.result()
    rows = res["rows"]
    if res["params_yaml"] is not None:
        atomic_write_text(params_dir / name, res["params_yaml"])
        rel = str((params_dir / name).relative_to(out))
        for r in rows:
            r["params_file"] = rel
    status = "failed" if any(r["status"] == "failed" for r in rows) else "ok"
    return {"sha256": sha, "options_key": key, "status": status, "rows": rows, "peak_rss_mb": res["peak_rss_mb"],
            "worker_pid": res["worker_pid"], "seconds": res["seconds"]}
