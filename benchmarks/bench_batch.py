"""Benchmark of tyrefit batch: throughput with 1 and 2 Dask workers against a sequential loop of tyrefit.fit.

    python benchmarks/bench_batch.py [--count 100] [--laps 5] [--distinct 10] [--workers 1,2]

It generates ``--distinct`` synthetic stints of ``--laps`` laps (tyrefit.synth, seeds 1..) and copies
them to ``--count`` recording files in a temporary folder (not committed; a copy costs the batch
the same as a new stint: each file is loaded, hashed and fitted on its own).  Then, on a warm
kernel cache:

* ``sequential``: one process, ``tyrefit.fit(tyrefit.load(f))`` for every file, one after the other;
* ``batch N``: ``tyrefit.batch.run_batch`` on a fresh LocalCluster of N single-threaded worker
  processes, into a fresh folder (cluster start-up included, as a user sees it).

It prints wall times, recordings per minute, the engine's overhead per recording (batch wall time
with one worker minus the sum of the tasks' own times, over the count) and the peak resident
memory each worker reported.  ``--json FILE`` also writes the figures.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import tempfile
import time
from pathlib import Path


def make_recordings(folder: Path, count: int, laps: int, distinct: int) -> list[Path]:
    from tyrefit.synth.generator import generate

    stints = []
    for seed in range(1, distinct + 1):
        path = folder / f"stint{seed:02d}_r000.mcap"
        generate(laps, seed=seed).write(path, truth_file=False)
        stints.append(path)
    files = []
    for i in range(count):
        src = stints[i % distinct]
        dst = src if i < distinct else folder / src.name.replace("_r000", f"_r{i:03d}")
        if dst != src:
            shutil.copy(src, dst)
        files.append(dst)
    return files


def sequential(files: list[Path]) -> float:
    import warnings

    import tyrefit
    from tyrefit.exceptions import TyrefitWarning

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TyrefitWarning)
        for f in files:
            tyrefit.fit(tyrefit.load(f))
    return time.perf_counter() - t0


def batch(files: list[Path], out: Path, workers: int) -> dict:
    from tyrefit.batch import run_batch

    t0 = time.perf_counter()
    res = run_batch([str(f) for f in files], out, workers=workers)
    wall = time.perf_counter() - t0
    task_seconds = sum({r["path"]: r["seconds"] for r in res.rows}.values())
    return {"workers": workers, "wall_s": wall, "task_s": task_seconds, "failed": res.failed,
            "peak_rss_mb": sorted(res.peak_rss_mb.values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--laps", type=int, default=5)
    ap.add_argument("--distinct", type=int, default=10)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="tyrefit-bench-batch-") as tmp:
        root = Path(tmp)
        (root / "in").mkdir()
        t0 = time.perf_counter()
        files = make_recordings(root / "in", args.count, args.laps, args.distinct)
        print(f"{len(files)} recordings of {args.laps} laps ({args.distinct} distinct stints) made in "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
        sequential(files[:1])  # warm the kernel cache and the imports
        seq = sequential(files)
        print(f"sequential tyrefit.fit: {seq:.1f} s, {60 * len(files) / seq:.1f} recordings/min, "
              f"{seq / len(files):.2f} s each; peak memory of this process "
              f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB", flush=True)
        figures = {"count": len(files), "laps": args.laps, "distinct": args.distinct, "sequential_s": seq,
                   "batches": []}
        for n in (int(v) for v in args.workers.split(",")):
            b = batch(files, root / f"out{n}", n)
            figures["batches"].append(b)
            print(f"batch, {n} worker(s): {b['wall_s']:.1f} s, {60 * len(files) / b['wall_s']:.1f} recordings/min, "
                  f"speed-up {seq / b['wall_s']:.2f}x over sequential; tasks' own time {b['task_s']:.1f} s; "
                  f"overhead {(b['wall_s'] - b['task_s'] / n) / len(files):.3f} s per recording; peak memory per "
                  f"worker {', '.join(f'{m:.0f}' for m in b['peak_rss_mb'])} MB", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
