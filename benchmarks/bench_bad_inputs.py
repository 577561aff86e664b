"""How long the CLI takes to refuse each case of the bad-input corpus (scripts/make_bad_inputs.py).

    python benchmarks/bench_bad_inputs.py [--repeat N] [--kind KIND ...]

Runs every case (or those of the given kinds, e.g. ``--kind security --kind yaml``) through the
installed ``tyrefit`` console script, N times (default 1), and prints the wall time per case (the fastest of the N runs), with the Python start-up time of
``tyrefit --help`` for comparison. The goal: every refused case within 5 s on a 2-core machine.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _corpus():
    spec = importlib.util.spec_from_file_location("make_bad_inputs", REPO / "scripts" / "make_bad_inputs.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _run(argv: list[str], env: dict, cwd: str) -> tuple[float, int]:
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, env=env, cwd=cwd, stdin=subprocess.DEVNULL, timeout=300)
    return time.perf_counter() - t0, proc.returncode


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--kind", action="append", help="only the cases of this kind (repeatable)")
    args = ap.parse_args()
    script = str(Path(sys.executable).with_name("tyrefit"))
    with tempfile.TemporaryDirectory(prefix="tyrefit-corpus-") as tmp:
        root = Path(tmp) / "corpus"
        cases = [c for c in _corpus().build(root) if not args.kind or c.kind in args.kind]
        env = {**os.environ, "TYREFIT_CACHE": os.environ.get("TYREFIT_CACHE", str(Path(tmp) / "cache"))}
        startup = min(_run([script, "--help"], env, tmp)[0] for _ in range(3))
        print(f"python start-up (tyrefit --help): {startup:.2f} s")
        rows = []
        for case in cases:
            times = []
            for _ in range(args.repeat):
                dt, code = _run([script, *case.argv(root)], {**env, **case.env}, tmp)
                times.append(dt)
            rows.append((min(times), case.name, case.code, code))
        for dt, name, want, got in sorted(rows, reverse=True):
            flag = "" if want == got else f"  (exit {got}, expected {want})"
            print(f"{dt:6.2f} s  {name}{flag}")
        refused = [r for r in rows if r[2] != 0]
        worst = max(refused)
        print(f"{len(rows)} cases, {len(refused)} refused; slowest refusal {worst[0]:.2f} s ({worst[1]}); "
              f"median {sorted(r[0] for r in refused)[len(refused) // 2]:.2f} s")


if __name__ == "__main__":
    main()
