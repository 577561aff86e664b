"""Fuzzing the game capture readers: any list of datagrams reads as a recording or raises a TyrefitError.

F1: datagrams of the bundled F1 25 capture (every packet id read), mutated (byte flips, cuts, a header
field overwritten, shuffled) and mixed with random ones.  Forza: packets of every documented length, built
from plausible field values, mutated the same way.  Each example is written as a capture and read with the
reader; the runs are derandomized, so CI sees the same examples every time.
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tyrefit.exceptions import TyrefitError, TyrefitWarning
from tyrefit.io.games import f1, f1_capture, forza
from tyrefit.io.games.capture import PacketScanner, write_capture
from tyrefit.io.raw import Diagnostics

REAL_F1 = Path(__file__).resolve().parents[2] / "telemetry" / "real" / "f1_25_race_start.mcap"
FUZZ = settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


def _f1_packets() -> list[bytes]:
    scan = PacketScanner(REAL_F1, f1.ENCODING)
    scan.run()
    by_id: dict[int, list[bytes]] = {}
    for p in scan.payloads:
        by_id.setdefault(p[6], []).append(p)
    return [p for ps in by_id.values() for p in ps[:15]]


def _forza_packet(size: int, k: int) -> bytes:
    arr = np.zeros(1, dtype=forza.LAYOUTS[size][1])
    arr["IsRaceOn"], arr["TimestampMS"], arr["VelocityZ"] = 1, 1000 + 16 * k, 30.0 + k % 7
    for w in forza.WHEELS:
        arr[f"SuspensionTravelMeters{w}"] = 0.05
        if size != 232:  # the Sled packet carries no tyre temperature
            arr[f"TireTemp{w}"] = 170.0 + k % 5
    return arr.tobytes()


F1_PACKETS = _f1_packets()


@st.composite
def mutated(draw: st.DrawFn, packets: list[bytes]) -> list[bytes]:
    chosen = draw(st.lists(st.sampled_from(packets), min_size=0, max_size=60))
    out = []
    for p in chosen:
        kind = draw(st.sampled_from(["keep", "keep", "flip", "cut", "field", "random"]))
        b = bytearray(p)
        if kind == "flip" and b:
            at = draw(st.integers(0, len(b) - 1))
            b[at] ^= 1 << draw(st.integers(0, 7))
        elif kind == "cut":
            b = b[:draw(st.integers(0, len(b)))]
        elif kind == "field" and len(b) >= 8:
            at = draw(st.integers(0, len(b) - 4))
            b[at:at + 4] = draw(st.sampled_from([b"\xff\xff\xff\xff", b"\x00\x00\xc0\x7f", b"\x00\x00\x80\x7f",
                                                 bytes(4), b"\xea\x07\x19\x00"]))
        elif kind == "random":
            b = bytearray(draw(st.binary(min_size=0, max_size=1500)))
        out.append(bytes(b))
    if draw(st.booleans()):
        out = draw(st.permutations(out))
    return out


def _read(datagrams: list[bytes], fmt, reader) -> None:
    """Read the datagrams as a capture: a recording of increasing times, or a TyrefitError."""
    try:
        rec, _ = _read_strict(datagrams, fmt, reader)
    except TyrefitError:
        return
    for ch in rec.channels.values():
        assert ch.t.shape == ch.v.shape and np.all(np.diff(ch.t) > 0)


def test_the_unmutated_packets_read():
    _read(F1_PACKETS, f1_capture.F1, f1.read_capture)
    _read([_forza_packet(331, k) for k in range(30)], forza.FORMAT, forza.read_capture)


@FUZZ
@given(mutated(F1_PACKETS))
def test_f1_datagrams_read_or_raise_a_tyrefit_error(datagrams):
    _read(datagrams, f1_capture.F1, f1.read_capture)


@FUZZ
@given(mutated([_forza_packet(n, k) for n in forza.LAYOUTS for k in range(6)]))
def test_forza_datagrams_read_or_raise_a_tyrefit_error(datagrams):
    _read(datagrams, forza.FORMAT, forza.read_capture)


@pytest.mark.parametrize("reader, fmt", [(f1.read_capture, f1_capture.F1), (forza.read_capture, forza.FORMAT)])
def test_random_datagrams_are_not_a_capture(reader, fmt):
    rng = np.random.default_rng(7)
    datagrams = [rng.bytes(int(n)) for n in rng.choice([200, 311, 324, 331, 1347], 200)]
    with pytest.raises(TyrefitError, match="not an? (F1|Forza) capture"):
        _read_strict(datagrams, fmt, reader)


def _read_strict(datagrams, fmt, reader):
    """(the recording the reader makes of the datagrams written as a capture, its warnings)."""
    diag = Diagnostics()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.mcap"
        write_capture(path, [(i * 50_000_000, d) for i, d in enumerate(datagrams)], fmt)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TyrefitWarning)
            return reader(path, None, diag), diag.warnings


def test_foreign_datagrams_among_a_games_packets_are_skipped_and_counted():
    junk = [bytes(range(60)) * 5, b"\xff" * 331, b"hello"]
    rec, said = _read_strict(F1_PACKETS + junk, f1_capture.F1, f1.read_capture)
    assert "3 of 63 datagram(s) are not F1 packets (no F1 packet header) and were skipped" in said
    assert "tread_temp_FL" in rec.channels
    real = [_forza_packet(331, k) for k in range(20)]
    bad = bytearray(real[3])
    bad[0:4] = (7).to_bytes(4, "little")  # IsRaceOn 7: no Data Out packet
    rec, said = _read_strict(real[:3] + [bytes(bad)] + real[4:], forza.FORMAT, forza.read_capture)
    assert any(w.startswith("1 of 20 331-byte datagram(s) do not parse as Forza Data Out packets") for w in said)
    assert rec.channels["speed"].t.size == 19
