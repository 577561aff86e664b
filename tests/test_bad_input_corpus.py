"""The bad-input corpus (scripts/make_bad_inputs.py) through the installed console script.

Each case must end with its exit code and message fragment, print no traceback, and leave every
file of the corpus as it was: no input overwritten, no old output changed, nothing new written.
"""

from __future__ import annotations

import importlib.util
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: a case still running after this long hangs (a refusal takes about a second; see
#: benchmarks/bench_bad_inputs.py for the measured times)
HANG_SECONDS = 10
#: the address space a case may use: more is a failure (MemoryError or a killed child)
MEMORY_BYTES = 2 * 1024**3


def _limit_memory() -> None:
    """In the child, before it runs: at most MEMORY_BYTES of address space."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


def _corpus_module():
    spec = importlib.util.spec_from_file_location("make_bad_inputs", REPO / "scripts" / "make_bad_inputs.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


CORPUS = _corpus_module()
CASES = [case for case, _ in CORPUS.cases()]


def console_script() -> Path:
    """The ``tyrefit`` script installed beside this interpreter (what a user runs)."""
    script = Path(sys.executable).with_name("tyrefit")
    if not script.exists():
        pytest.fail(f"the console script {script} is not installed: pip install -e '.[test]' first")
    return script


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus")
    return root, {c.name: c for c in CORPUS.build(root)}


def _snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root``: a file by its mode, size, modification time and inode (an atomic
    replace changes the inode); a folder by its mode only (probing whether a folder is writable
    touches its time)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            key = str(p.relative_to(root))
            out[key] = (st.st_mode,) if name in dirnames else (st.st_mode, st.st_size, st.st_mtime_ns, st.st_ino)
    return out


def test_the_corpus_is_large_and_covers_every_kind():
    kinds = {c.kind for c in CASES}
    assert len(CASES) >= 60
    assert kinds >= {"usage", "output", "params", "plugin", "physics", "csv", "mcap", "security", "yaml"}
    assert len({c.name for c in CASES}) == len(CASES)
    assert all(c.fragment for c in CASES)


@pytest.mark.parametrize("name", [c.name for c in CASES])
def test_case(name, corpus, tmp_path):
    root, built = corpus
    case = built[name]
    env = {**os.environ, "TYREFIT_CACHE": os.environ.get("TYREFIT_CACHE", str(tmp_path / "cache")),
           "COLUMNS": "200", **case.env}
    before = _snapshot(root)
    try:
        proc = subprocess.run([str(console_script()), *case.argv(root)], capture_output=True, text=True, env=env,
                              cwd=tmp_path, timeout=HANG_SECONDS, stdin=subprocess.DEVNULL, preexec_fn=_limit_memory)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{name} hangs: still running after {HANG_SECONDS} s")
    text = proc.stdout + proc.stderr
    assert "Traceback" not in text, text
    assert proc.returncode == case.code, text
    assert case.fragment in " ".join(text.split()), text
    assert _snapshot(root) == before
