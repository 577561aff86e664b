"""Fuzzing the MCAP reader: a mutated file loads or raises a TyrefitError, never anything else.

The mutations (byte flips, truncations, inserted and deleted spans, overwritten
record length fields, garbage near record headers) are applied to the bundled
``telemetry/lap.mcap`` (the smallest bundled MCAP file, 1.6 MB) and to small
files written here with other encodings, compressions and layouts.  The runs
are derandomized, so CI sees the same examples every time.
"""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tyrefit.exceptions import TyrefitError, TyrefitWarning
from tyrefit.io import load, write_mcap
from tests.support.demo import demo_frame

LAP = Path(__file__).resolve().parents[2] / "telemetry" / "lap.mcap"
GENERATED = {
    "protobuf-lz4": {"encoding": "protobuf", "compression": "lz4", "chunk_size": 8192},
    "ros2-uncompressed": {"encoding": "ros2", "compression": "none", "chunk_size": 8192},
    "json-unchunked": {"chunked": False},
    "json-unindexed": {"indexed": False, "chunk_size": 8192},
}
LENGTHS = [0, 1, 5, 21, 22, 4096, 2**31, 2**32, 2**40, 2**63 - 1, 2**63, 2**64 - 1]


def _record_starts(data: bytes) -> list[int]:
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, ln = struct.unpack_from("<BQ", data, pos)
        out.append(pos)
        if op == 0x02:
            break
        pos += 9 + ln
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[bytes, list[int]]]:
    tmp = tmp_path_factory.mktemp("fuzz-corpus")
    frame = demo_frame(2.0, 100.0, 50.0, lap_time=1.0, carcass=True, seed=5)
    files = {"lap": LAP.read_bytes()}
    for name, options in GENERATED.items():
        files[name] = write_mcap(frame, tmp / f"{name}.mcap", **options).read_bytes()
    return {name: (data, _record_starts(data)) for name, data in files.items()}


@st.composite
def mutation(draw: st.DrawFn, size: int, starts: list[int]) -> tuple:
    kind = draw(st.sampled_from(["flip", "truncate", "insert", "delete", "length", "header", "span"]))
    at = draw(st.integers(0, size - 1))
    if kind == "flip":
        return kind, at, 1 << draw(st.integers(0, 7))
    if kind == "truncate":
        return kind, at, None
    if kind == "insert":
        return kind, at, draw(st.binary(min_size=1, max_size=64))
    if kind == "delete":
        return kind, at, draw(st.integers(1, 4096))
    start = draw(st.sampled_from(starts))
    if kind == "length":
        return kind, start, draw(st.sampled_from(LENGTHS) | st.integers(0, 2**64 - 1))
    if kind == "header":  # any byte of a record header or of the first bytes of its body
        return kind, start + draw(st.integers(0, 48)), draw(st.integers(0, 255))
    return kind, start + draw(st.integers(0, 64)), draw(st.binary(min_size=1, max_size=32))


def _apply(data: bytearray, change: tuple) -> bytearray:
    kind, at, arg = change
    at = min(at, len(data) - 1)
    if kind == "flip":
        data[at] ^= arg
    elif kind == "truncate":
        del data[at:]
    elif kind == "insert":
        data[at:at] = arg
    elif kind == "delete":
        del data[at:at + arg]
    elif kind == "length":
        if at + 9 <= len(data):
            struct.pack_into("<Q", data, at + 1, arg)
    elif kind == "header":
        data[at] = arg
    else:
        data[at:at + len(arg)] = arg
    return data


@settings(max_examples=100, deadline=5000, derandomize=True, database=None, print_blob=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_mutated_mcap_loads_or_raises_a_tyrefit_error(data: st.DataObject, corpus: dict,
                                                     tmp_path_factory: pytest.TempPathFactory) -> None:
    name = data.draw(st.sampled_from(sorted(corpus)), label="file")
    original, starts = corpus[name]
    changes = data.draw(st.lists(mutation(len(original), starts), min_size=1, max_size=4), label="mutations")
    raw = bytearray(original)
    for change in changes:
        if len(raw) > 8:
            raw = _apply(raw, change)
    path = tmp_path_factory.getbasetemp() / "fuzzed.mcap"
    path.write_bytes(bytes(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TyrefitWarning)
        try:
            load(path)
        except TyrefitError:
            pass
