"""Diagnose speed (issues 5 and 14): a 3-lap stint, 4 corners, the whole candidate library ranked.

    python benchmarks/bench_diagnose.py
    python benchmarks/bench_diagnose.py --against DIR [--repeat 5]

Alone, it times this checkout: the first diagnosis (which may compile), the warm one and the warm one
without the lap-by-lap stability fits (issue 5's target: under 10 s).

With ``--against DIR`` (another checkout, e.g. ``git worktree add /tmp/base 6105363``) it compares the
ordinary diagnosis (``diagnose(tel, fit(tel))``, regimes included) of the two: two worker processes, one
importing tyrefit from this checkout and one from ``DIR``, load the same generated stints (written by
this checkout), fit them with their own code and diagnose each once to warm up; then each repetition
times one diagnosis per case in each worker in turn, the order alternating, so that both see the same
load.  Per case it prints the median and range of the wall and CPU seconds (CPU: all threads of the
worker process, less sensitive than wall time to other work on a shared machine) and the ratio of the
medians (this checkout over ``DIR``), then the median and range of the ratios within a repetition.
``--json DIR2`` writes each worker's per-corner regimes, location and verdict to
``DIR2/<worker>_<case>.json`` for comparing results.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = (None, "sensor_lag")
LAPS = 3
SEED = 1
ROOT = Path(__file__).resolve().parents[1]


def _name(effect: str | None) -> str:
    return effect or "none"


def _write_cases(folder: Path) -> dict[str, Path]:
    from tyrefit.synth.generator import generate

    paths = {}
    for effect in CASES:
        path = folder / f"{_name(effect)}.mcap"
        if not path.exists():
            generate(LAPS, seed=SEED, effects=[effect] if effect else None).write(path, truth_file=False)
        paths[_name(effect)] = path
    return paths


def _api():
    """load, fit and diagnose, from this checkout or an older one (where fit lived in ``tyrefit.fit``)."""
    import tyrefit.io as tio
    from tyrefit.diagnostics import diagnose

    try:
        from tyrefit.fitting import fit
    except ImportError:
        from tyrefit.fit import fit
    return tio.load, fit, diagnose


def _alone() -> None:
    load, fit, diagnose = _api()
    paths = _write_cases(Path(tempfile.mkdtemp(prefix="tyrefit-bench-")))
    for effect in CASES:
        tel = load(paths[_name(effect)])
        res = fit(tel)
        t0 = time.perf_counter()
        d = diagnose(tel, res)
        first = time.perf_counter() - t0
        times = []
        for _ in range(2):
            t0 = time.perf_counter()
            d = diagnose(tel, res)
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        diagnose(tel, res, stability=False)
        nostab = time.perf_counter() - t0
        best = {c: d[c].candidates[0].name for c in d.corners}
        print(f"hidden effect {_name(effect):12s}: diagnose 4 corners, {len(d['FL'].candidates)} candidates: "
              f"first {first:.2f} s (may compile), warm {min(times):.2f} s, warm without stability {nostab:.2f} s"
              f"   target < 10 s; missing_effect {[d[c].missing_effect for c in d.corners]}, best {best}")


def _results(d) -> dict:
    """Per corner: the regimes, where the missing heat sits and the verdict (what the checkout reports)."""
    out = {}
    summary = d.to_dict() if hasattr(d, "to_dict") else d.summary()
    for c, cd in summary["corners"].items():
        out[c] = {k: cd.get(k) for k in ("regimes", "missing_heat_location", "verdict", "rmse_C")}
    return out


def _worker(folder: Path, dump: Path | None, label: str) -> None:
    """Serve timings: one line per request (a case name), one JSON line back."""
    load, fit, diagnose = _api()

    cases = {}
    for effect in CASES:
        tel = load(folder / f"{_name(effect)}.mcap")
        res = fit(tel)
        d = diagnose(tel, res)
        if dump is not None:
            (dump / f"{label}_{_name(effect)}.json").write_text(json.dumps(_results(d), indent=1, default=_plain))
        cases[_name(effect)] = (tel, res)
    print("ready", flush=True)
    for line in sys.stdin:
        tel, res = cases[line.strip()]
        t0, c0 = time.perf_counter(), time.process_time()
        diagnose(tel, res)
        print(json.dumps({"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0}), flush=True)


def _plain(o):
    return o.tolist() if hasattr(o, "tolist") else str(o)


def _start(label: str, root: Path, folder: Path, dump: Path | None) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(root))
    cmd = [sys.executable, __file__, "--worker", label, "--data", str(folder)]
    if dump is not None:
        cmd += ["--json", str(dump)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, cwd=root)
    return proc


def _ask(proc: subprocess.Popen, case: str) -> dict:
    proc.stdin.write(case + "\n")
    proc.stdin.flush()
    return json.loads(proc.stdout.readline())


def _spread(xs: list[float]) -> str:
    return f"{statistics.median(xs):.2f} s [{min(xs):.2f}-{max(xs):.2f}]"


def _compare(against: Path, repeat: int, dump: Path | None) -> None:
    folder = Path(tempfile.mkdtemp(prefix="tyrefit-bench-"))
    _write_cases(folder)
    if dump is not None:
        dump.mkdir(parents=True, exist_ok=True)
    workers = {"this": _start("this", ROOT, folder, dump),
               "against": _start("against", against.resolve(), folder, dump)}
    for label, proc in workers.items():
        if proc.stdout.readline().strip() != "ready":
            raise SystemExit(f"the {label} worker failed to start")
    times = {(w, _name(e)): [] for w in workers for e in CASES}
    for k in range(repeat):
        order = list(workers) if k % 2 == 0 else list(reversed(workers))
        for effect in CASES:
            for w in order:
                times[w, _name(effect)].append(_ask(workers[w], _name(effect)))
    for proc in workers.values():
        proc.stdin.close()
        proc.wait()
    print(f"ordinary diagnosis, {LAPS} laps, 4 corners, {repeat} interleaved repetitions; this = {ROOT}, "
          f"against = {against}")
    for effect in CASES:
        row = [f"{_name(effect):11s}"]
        med = {}
        for w in workers:
            wall = [t["wall"] for t in times[w, _name(effect)]]
            cpu = [t["cpu"] for t in times[w, _name(effect)]]
            med[w] = (statistics.median(wall), statistics.median(cpu))
            row.append(f"{w}: wall {_spread(wall)}, cpu {_spread(cpu)}")
        row.append(f"ratio this/against: wall {med['this'][0] / med['against'][0]:.2f}, "
                   f"cpu {med['this'][1] / med['against'][1]:.2f}")
        # the two workers' times in one repetition share its load: their ratios vary less than the times
        paired = {k: [a[k] / b[k] for a, b in zip(times["this", _name(effect)], times["against", _name(effect)])]
                  for k in ("wall", "cpu")}
        row.append("paired ratios: " + ", ".join(
            f"{k} {statistics.median(v):.2f} [{min(v):.2f}-{max(v):.2f}]" for k, v in paired.items()))
        print("  ".join(row))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", type=Path, help="another checkout to compare with, interleaved")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved repetitions (with --against)")
    ap.add_argument("--json", type=Path, help="write each worker's regimes, location and verdict here")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--data", type=Path, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        _worker(a.data, a.json, a.worker)
    elif a.against:
        _compare(a.against, a.repeat, a.json)
    else:
        _alone()


if __name__ == "__main__":
    main()
