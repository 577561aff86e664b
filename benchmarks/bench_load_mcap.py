"""Benchmark: load a 30-lap MCAP file in the default layout.

Acceptance target (issue 2): a 30-lap file (JSON messages, zstd chunks, forces
at 100 Hz, temperatures at 50 Hz, about 1.7 million messages) loads in under
20 s and under 2 GB of memory.

The file is generated once from seeded smooth demo signals
(:func:`tests.support.demo.demo_frame`, 30 laps of 80 s) into a temporary
directory (``--dir``, default the system temp dir; reused when present), then
loaded in a fresh child process so that the peak RSS measured (``VmHWM`` of
/proc/self/status, else ``ru_maxrss``) is that of the load alone.
The child also times the stages (raw read + decode, units, alignment).

Run:  python benchmarks/bench_load_mcap.py [--laps 30] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: the repository root, for the test-data generator in tests/support (not shipped with the package)
REPO = Path(__file__).resolve().parents[1]


def make_file(path: Path, laps: int, lap_time: float, seed: int) -> dict:
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from tests.support.demo import demo_frame
    from tyrefit.io.writers import write_mcap

    t = time.perf_counter()
    df = demo_frame(laps * lap_time, 100.0, 50.0, lap_time=lap_time, seed=seed)
    write_mcap(df, path, encoding="json", compression="zstd", metadata={"generator": "bench_load_mcap",
                                                                       "seed": str(seed)})
    return {"rows": len(df), "seconds": time.perf_counter() - t}


def peak_rss_kib() -> float:
    """Peak resident memory of this process [KiB].

    Linux: ``VmHWM`` from /proc/self/status (``ru_maxrss`` would also count the
    parent's memory at fork time, since it survives exec); elsewhere ``ru_maxrss``.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1])
    except OSError:
        pass
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def child(path: str) -> None:
    """Load ``path`` once and print timings and peak RSS as JSON (runs in a fresh process)."""
    import warnings

    from tyrefit.exceptions import TelemetryWarning
    from tyrefit.io.align import build_telemetry, convert_units
    from tyrefit.io.loader import read_raw
    from tyrefit.io.raw import Diagnostics

    warnings.simplefilter("ignore", TelemetryWarning)
    t0 = time.perf_counter()
    diag = Diagnostics()
    rec, cmap = read_raw(path, None, diag)
    t1 = time.perf_counter()
    convert_units(rec)
    t2 = time.perf_counter()
    tel = build_telemetry(rec, cmap, diag)
    t3 = time.perf_counter()
    n_msgs = sum(e.n_samples for e in rec.entries if e.kind == "topic")
    rss_kib = peak_rss_kib()
    print(json.dumps({"read_decode_s": t1 - t0, "units_s": t2 - t1, "align_s": t3 - t2, "total_s": t3 - t0,
                      "messages": n_msgs, "rows": len(tel.data), "laps": len(tel.meta.laps),
                      "peak_rss_mb": rss_kib / 1024, "warnings": len(tel.meta.warnings)}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--laps", type=int, default=30)
    ap.add_argument("--lap-time", type=float, default=80.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dir", default=tempfile.gettempdir())
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.child)
        return
    path = Path(args.dir) / f"tyrefit_bench_{args.laps}laps_seed{args.seed}.mcap"
    if not path.exists():
        print(f"generating {path} ...", flush=True)
        info = make_file(path, args.laps, args.lap_time, args.seed)
        print(f"  {info['rows']} rows written in {info['seconds']:.1f} s", flush=True)
    size_mb = path.stat().st_size / 1e6
    runs = []
    for _ in range(args.repeat):
        out = subprocess.run([sys.executable, __file__, "--child", str(path)], capture_output=True, text=True,
                             check=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    best = min(runs, key=lambda r: r["total_s"])
    print()
    print(f"file: {path.name}  ({size_mb:.1f} MB, {best['messages']} messages, {args.laps} laps, JSON + zstd)")
    print(f"{'run':>4} {'read+decode s':>14} {'units s':>8} {'align s':>8} {'total s':>8} {'peak RSS MB':>12}")
    for i, r in enumerate(runs, 1):
        print(f"{i:>4} {r['read_decode_s']:>14.2f} {r['units_s']:>8.2f} {r['align_s']:>8.2f} "
              f"{r['total_s']:>8.2f} {r['peak_rss_mb']:>12.0f}")
    ok = best["total_s"] < 20 and max(r["peak_rss_mb"] for r in runs) < 2048
    print(f"target: < 20 s and < 2048 MB -> {'PASS' if ok else 'FAIL'} "
          f"(best {best['total_s']:.2f} s, {1e6 * best['read_decode_s'] / best['messages']:.2f} us/message read+decode)")


if __name__ == "__main__":
    main()
