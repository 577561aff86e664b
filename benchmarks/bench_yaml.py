"""How fast the bounded YAML loader refuses an alias bomb, against reading a real parameter file.

    python benchmarks/bench_yaml.py [--repeat N]

In process (no Python start-up): ``tyrefit.yamlfile.parse_yaml`` on a "billion laughs" document
(nine levels of ten aliases: 10^9 values once expanded, 700 bytes), on one nested 40 deep, and on the
text of a four-corner parameter file written by ``tyrefit fit``; the fastest of N runs each.  The goal:
a refusal well under a second, and no slower than reading the real file.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

from tyrefit.exceptions import TyrefitError
from tyrefit.yamlfile import parse_yaml

REPO = Path(__file__).resolve().parents[1]


def _laughs():
    spec = importlib.util.spec_from_file_location("bad_inputs_security", REPO / "scripts" / "bad_inputs_security.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.laughs


def _params_text() -> str:
    """A four-corner parameter file as ``tyrefit fit`` writes it (the corpus's valid one)."""
    import tempfile

    spec = importlib.util.spec_from_file_location("make_bad_inputs", REPO / "scripts" / "make_bad_inputs.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    with tempfile.TemporaryDirectory() as tmp:
        module._params_file(Path(tmp) / "p.yaml")
        return (Path(tmp) / "p.yaml").read_text()


def _best(text: str, repeat: int) -> tuple[float, str]:
    times, outcome = [], ""
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            parse_yaml(text, "f")
            outcome = "loaded"
        except TyrefitError as exc:
            outcome = "refused: " + str(exc)[3:70] + "…"
        times.append(time.perf_counter() - t0)
    return min(times), outcome


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    laughs = _laughs()
    docs = {"billion laughs (10^9 values)": laughs(9), "nested 40 deep": "[" * 40 + "]" * 40,
            "parameter file (4 corners)": _params_text()}
    for name, text in docs.items():
        dt, outcome = _best(text, args.repeat)
        print(f"{1e3 * dt:8.2f} ms  {name:30s} {len(text):6d} bytes  {outcome}")


if __name__ == "__main__":
    main()
