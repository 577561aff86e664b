"""Diagnose speed (issue 5): a 3-lap stint, 4 corners, the whole candidate library ranked.

    python benchmarks/bench_diagnose.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path


def main() -> None:
    import tyrefit.io as tio
    from tyrefit.diagnostics import diagnose
    from tyrefit.fit import fit
    from tyrefit.synth.generator import generate

    tmp = Path(tempfile.mkdtemp(prefix="tyrefit-bench-"))
    for effect in (None, "sensor_lag"):
        path = tmp / f"{effect}.mcap"
        generate(3, seed=1, effects=[effect] if effect else None).write(path, truth_file=False)
        tel = tio.load(path)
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
    for c, cd in d.to_dict()["corners"].items():
        out[c] = {k: cd.get(k) for k in ("regimes", "missing_heat_location", "verdict", "rmse_C")}
    return out


def _worker(folder: Path, dump: Path | None, label: str) -> None:
    """Serve timings: one line per request (a case name), one JSON line back."""
    import tyrefit.io as tio
    from tyrefit.diagnostics import diagnose
    from tyrefit.fit import fit

    cases = {}
    for effect in CASES:
        tel = tio.load(folder / f"{_name(effect)}.mcap")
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
    workers = {"this": _start("this", ROOT, folder, dump), "against": _start("against", against.resolve(), folder, dump)}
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
