"""The same canonical frame written in every supported encoding loads back to the same frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tyrefit.io import load, write_csv, write_mcap, write_motec_csv

SAMPLED = [f"{b}_{c}" for b in ("tread_temp", "carcass_temp") for c in ("FL", "FR", "RL", "RR")]
MOTEC_UNITS = {"speed": "km/h", "wheel_vx": "kph", "fx": "kN", "fy": "kN", "fz": "kN", "slip_angle": "deg",
               "slip_ratio": "%", "tread_temp_FL": "F", "tread_temp_FR": "K", "tread_temp_RL": "degF",
               "carcass_temp": "K", "ambient_temp": "F", "distance": "km"}


def _write(kind: str, frame: pd.DataFrame, path: Path) -> Path:
    meta = {"generator": "test", "seed": "3"}
    if kind == "csv":
        return write_csv(frame, path.with_suffix(".csv"), metadata=meta)
    if kind == "motec":
        return write_motec_csv(frame, path.with_suffix(".csv"), units=MOTEC_UNITS, metadata=meta)
    p = path.with_suffix(".mcap")
    options = {
        "json-zstd": {},
        "json-lz4": {"compression": "lz4"},
        "json-uncompressed": {"compression": "none"},
        "ros2": {"encoding": "ros2"},
        "protobuf": {"encoding": "protobuf", "compression": "lz4"},
        "unindexed": {"indexed": False},
        "unindexed-unchunked": {"indexed": False, "chunked": False},
        "topic-order-small-chunks": {"order": "topic", "chunk_size": 4096},
    }[kind]
    return write_mcap(frame, p, metadata=meta, **options)


KINDS = ["csv", "motec", "json-zstd", "json-lz4", "json-uncompressed", "ros2", "protobuf", "unindexed",
         "unindexed-unchunked", "topic-order-small-chunks"]


@pytest.mark.parametrize("kind", KINDS)
def test_round_trip(kind: str, frame: pd.DataFrame, reference: pd.DataFrame, tmp_path: Path) -> None:
    path = _write(kind, frame, tmp_path / kind)
    tel = load(path)
    data = tel.data
    assert list(data.columns) == list(reference.columns)
    np.testing.assert_allclose(data.index.to_numpy(), reference.index.to_numpy(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(data.to_numpy(), reference.to_numpy(), rtol=1e-9, atol=1e-9, equal_nan=True)
    expected_mask = reference[SAMPLED].notna()
    assert list(tel.measured.columns) == SAMPLED
    assert (tel.measured.to_numpy() == expected_mask.to_numpy()).all()
    assert tel.meta.warnings == []
    assert tel.meta.provenance.get("generator") == "test"
    assert tel.meta.grid_rate_hz == 100
    assert tel.meta.segments == [(0, len(reference))]
    assert [lap.lap for lap in tel.meta.laps] == [1, 2]
    assert all(lap.complete for lap in tel.meta.laps)
    assert tel.meta.laps[0].duration == pytest.approx(1.5)
    assert len(tel.meta.sha256) == 64


def test_formats_are_recognised_from_content(frame: pd.DataFrame, tmp_path: Path) -> None:
    # the file name says nothing: the loader sniffs magic bytes / CSV header
    a = write_mcap(frame, tmp_path / "data.csv", encoding="ros2")
    b = write_motec_csv(frame, tmp_path / "data.mcap")
    c = write_csv(frame, tmp_path / "data.bin")
    assert load(a).meta.format == "mcap/ros2msg"
    assert load(b).meta.format == "motec-csv"
    assert load(c).meta.format == "csv"


def test_protobuf_and_ros2_formats_are_named(frame: pd.DataFrame, tmp_path: Path) -> None:
    assert load(write_mcap(frame, tmp_path / "p.mcap", encoding="protobuf")).meta.format == "mcap/protobuf"
    assert load(write_mcap(frame, tmp_path / "j.mcap")).meta.format == "mcap/json"


def test_canonical_csv_is_exact(frame: pd.DataFrame, reference: pd.DataFrame, tmp_path: Path) -> None:
    """repr floats round-trip bit for bit."""
    tel = load(write_csv(frame, tmp_path / "x.csv"))
    a = tel.data.to_numpy()
    b = reference.to_numpy()
    assert np.array_equal(a, b, equal_nan=True)


def test_channel_info_records_source_units_and_rates(frame: pd.DataFrame, tmp_path: Path) -> None:
    tel = load(write_motec_csv(frame, tmp_path / "m.csv", units=MOTEC_UNITS))
    info = tel.meta.channels
    assert info["speed"].source == "Ground Speed"
    assert info["speed"].source_unit == "km/h"
    assert info["tread_temp_FR"].source_unit == "K"
    assert info["fx_FL"].rate_hz == 100
    assert info["tread_temp_FL"].rate_hz == 50
    assert info["tread_temp_FL"].missing_share == pytest.approx(0.5)
    assert info["fx_FL"].missing_share == 0


def test_writers_are_atomic_and_leave_no_temp_files(frame: pd.DataFrame, tmp_path: Path) -> None:
    write_csv(frame, tmp_path / "a.csv")
    write_mcap(frame, tmp_path / "a.mcap")
    with pytest.raises(ValueError, match="encoding"):
        write_mcap(frame, tmp_path / "b.mcap", encoding="cbor")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.mcap"]


def test_writer_rejects_unknown_columns(frame: pd.DataFrame, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not canonical"):
        write_csv(frame.assign(bogus=1.0), tmp_path / "a.csv")


def test_indexed_fast_path_matches_record_scan(frame: pd.DataFrame, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Chunks grouped from their MessageIndex records give the same data as scanning the records."""
    from tyrefit.io.mcap import reader as mcap_reader

    used = []
    original = mcap_reader._Scanner._indexed_groups

    def spy(self, raw, index):  # noqa: ANN001, ANN202
        out = original(self, raw, index)
        used.append(out is not None)
        return out

    monkeypatch.setattr(mcap_reader._Scanner, "_indexed_groups", spy)
    fast = load(write_mcap(frame, tmp_path / "i.mcap", chunk_size=8192))
    assert sum(used) >= 3  # every chunk after the first (which holds the Channel records)
    slow = load(write_mcap(frame, tmp_path / "u.mcap", chunk_size=8192, indexed=False))
    pd.testing.assert_frame_equal(fast.data, slow.data)
    pd.testing.assert_frame_equal(fast.measured, slow.measured)


@pytest.mark.parametrize("encoding", ["json", "ros2", "protobuf"])
@pytest.mark.parametrize("indexed", [True, False])
def test_written_mcap_reads_with_the_official_reader(encoding: str, indexed: bool, frame: pd.DataFrame,
                                                     tmp_path: Path) -> None:
    """Files from the bulk writer are valid MCAP for the mcap package and its decoders (CRCs checked)."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
    from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

    path = write_mcap(frame, tmp_path / "a.mcap", encoding=encoding, indexed=indexed, chunk_size=16384,
                      metadata={"k": "v"})
    n_expected = len(frame) * 5 + 2 * int(frame["tread_temp_FL"].notna().sum()) * 4
    with open(path, "rb") as fh:
        records = list(StreamReader(fh, validate_crcs=True).records)
    assert sum(type(r).__name__ == "Message" for r in records) == n_expected
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True, decoder_factories=[Ros2Decoders(), ProtobufDecoders()])
        summary = reader.get_summary()
        if indexed:
            assert summary.statistics.message_count == n_expected
            assert len(summary.chunk_indexes) > 1
        else:
            assert summary is None
        if encoding == "json":
            import json

            decoded = [json.loads(m.data) for _s, _c, m in reader.iter_messages(topics=["/tyre/FR"])]
        else:
            decoded = [m.decoded_message for m in reader.iter_decoded_messages(topics=["/tyre/FR"])]
    assert len(decoded) == len(frame)
    first = decoded[0]
    value = first["fx"] if isinstance(first, dict) else first.fx
    assert value == pytest.approx(frame["fx_FR"].iloc[0])
