"""Readers register themselves: a new format is one Reader, and load() dispatches to it."""

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.exceptions import FileFormatError
from tyrefit.io.raw import RawChannel, RawRecording
from tyrefit.io.readers import Reader, reader_for, readers, register, unregister

CORNERS = ("FL", "FR", "RL", "RR")


def _read_tlog(path, cmap, diag):
    """A made-up logger format, defined only here: a 'TLOG1' line, then 'time speed fz tread' rows
    for one car whose four corners share the same numbers."""
    rows = np.loadtxt(path, skiprows=1)
    t = rows[:, 0]
    rec = RawRecording(source=str(path), format="tlog")
    rec.channels["speed"] = RawChannel("speed", "col1", "km/h", t, rows[:, 1])
    for c in CORNERS:
        for name, v in (("wheel_vx", rows[:, 1] / 3.6), ("fx", 0 * t), ("fy", 0 * t), ("fz", rows[:, 2]),
                        ("slip_angle", 0 * t), ("slip_ratio", 0 * t), ("tread_temp", rows[:, 3])):
            unit = "m/s" if name == "wheel_vx" else None
            rec.channels[f"{name}_{c}"] = RawChannel(f"{name}_{c}", name, unit, t, v)
    return rec


@pytest.fixture
def tlog_reader():
    reader = register(Reader("tlog", "made-up test logger", lambda path, head: head.startswith(b"TLOG1"),
                             _read_tlog, priority=50))
    yield reader
    unregister("tlog")


def _write_tlog(path):
    t = np.arange(0.0, 20.0, 0.1)
    rows = np.column_stack([t, np.full_like(t, 180.0), np.full_like(t, 4000.0), 80.0 - 0.1 * t])
    path.write_text("TLOG1\n" + "\n".join(" ".join(f"{v:.4f}" for v in r) for r in rows) + "\n")
    return path


def test_a_registered_reader_is_asked_and_reads_the_file(tlog_reader, tmp_path):
    path = _write_tlog(tmp_path / "run.log")
    assert tio.detect_format(path) == "tlog"
    tel = tio.load(path)
    assert tel.meta.format == "tlog" and tel.corners == list(CORNERS)
    # units declared by the reader are converted: 180 km/h is 50 m/s
    assert np.allclose(tel.channel("speed"), 50.0)
    assert len(tel.data) == 200
    sim = tio.load(path)  # the same file loads the same way twice
    assert sim.meta.sha256 == tel.meta.sha256


def test_the_built_in_readers_come_in_order_and_the_fallback_explains(tmp_path):
    names = [r.name for r in readers()]
    assert names.index("mcap") < names.index("motec-csv") < names.index("csv") == len(names) - 1
    binary = tmp_path / "x.bin"
    binary.write_bytes(b"\x00\x01\x02TLOG1")
    with pytest.raises(FileFormatError):
        reader_for(binary, binary.read_bytes())
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(b"\x89MC")
    with pytest.raises(FileFormatError, match="MCAP file cut off inside its magic bytes"):
        tio.detect_format(cut)


def test_without_its_reader_the_file_is_refused_as_text_that_is_not_csv(tmp_path):
    path = _write_tlog(tmp_path / "run.log")  # the tlog reader is not registered here
    with pytest.raises(FileFormatError, match=r"not an MCAP or CSV file: the first line has no comma-separated "
                                              r"fields \('TLOG1'\)"):
        tio.load(path)


def test_register_takes_only_a_reader():
    with pytest.raises(TypeError, match="register\\(\\) takes a Reader, got dict"):
        register({"name": "x"})
