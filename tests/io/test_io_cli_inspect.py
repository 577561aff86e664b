"""`tyrefit inspect`: tables, --json, and bad input as two lines on stderr with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import simple_frame
from test_io_bad_input import _frame_messages, _raw_mcap
from tyrefit.cli import main
from tyrefit.io import write_csv, write_mcap, write_motec_csv

REPO = Path(__file__).resolve().parents[2]


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_inspect_table(tmp_path: Path, capsys: pytest.CaptureFixture[str], frame) -> None:  # noqa: ANN001
    path = write_mcap(frame, tmp_path / "a.mcap")
    code, out, err = run(["inspect", str(path)], capsys)
    assert code == 0, err
    assert "/tyre/FL" in out and "tread_temp_FL" in out
    assert "Canonical channels per corner" in out
    assert "Laps: 2" in out
    assert "Quality warnings: none" in out


def test_inspect_json(tmp_path: Path, capsys: pytest.CaptureFixture[str], frame) -> None:  # noqa: ANN001
    path = write_motec_csv(frame, tmp_path / "m.csv", units={"speed": "km/h"})
    code, out, err = run(["inspect", str(path), "--json"], capsys)
    assert code == 0, err
    rep = json.loads(out)
    assert rep["format"] == "motec-csv"
    speed = next(e for e in rep["source_channels"] if e["name"] == "Ground Speed")
    assert speed["unit"] == "km/h" and speed["canonical"] == "speed" and speed["rate_hz"] == 100
    tread = next(e for e in rep["source_channels"] if e["name"] == "Tyre Temp FL Centre")
    assert tread["missing_share"] == pytest.approx(0.5) and tread["rate_hz"] == 50
    assert rep["canonical"]["per_corner"]["tread_temp"]["RR"] == "present"
    assert rep["canonical"]["per_corner"]["brake_temp"]["FL"] == "missing"
    assert [lap["lap"] for lap in rep["laps"]] == [1, 2]
    assert rep["laps"][0]["duration_s"] == pytest.approx(1.5)
    assert rep["warnings"] == [] and rep["error"] is None


def test_inspect_shows_quality_warnings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    df = simple_frame(2.0)
    df.loc[50:59, "fx_RR"] = np.nan
    df["tread_temp_FL"] = np.nan
    code, out, err = run(["inspect", str(write_csv(df, tmp_path / "a.csv")), "--json"], capsys)
    assert code == 0, err
    rep = json.loads(out)
    assert any("fx_RR" in w and "interpolated" in w for w in rep["warnings"])
    assert rep["unusable_corners"] == {"FL": "tread temperature channel tread_temp_FL holds no reading"}
    assert rep["canonical"]["per_corner"]["tread_temp"]["FL"] == "empty"


def test_inspect_with_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    df = simple_frame(1.0).rename(columns={"speed": "v_car"})
    path = tmp_path / "a.csv"
    df.to_csv(path, index=False)
    cmap = tmp_path / "map.yaml"
    cmap.write_text("channels:\n  speed: {column: v_car, unit: km/h}\n")
    code, out, err = run(["inspect", str(path), "--map", str(cmap), "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["channel_map"] == str(cmap)


def _bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    empty = tmp / "empty.csv"
    empty.write_bytes(b"")
    binary = tmp / "bin.dat"
    binary.write_bytes(bytes(range(256)))
    kelvin = simple_frame(0.5)
    kelvin["tread_temp_FL"] += 273.15
    back = simple_frame(0.5)
    back.loc[10, "time"] = 0.0
    full = write_mcap(simple_frame(1.0), tmp / "full.mcap")
    bad_json = tmp / "bad.mcap"
    data = full.read_bytes()
    return {
        "missing": (tmp / "nope.csv", "no such file"),
        "empty": (empty, "is empty"),
        "not-mcap-csv": (binary, "not an MCAP or CSV file"),
        "channel-missing": (write_csv(simple_frame(0.5).drop(columns=["fy_RL"]), tmp / "m.csv"),
                            "required channel(s) missing: fy_RL"),
        "kelvin": (write_csv(kelvin, tmp / "k.csv"), "looks like Kelvin"),
        "timestamps": (write_csv(back, tmp / "t.csv"), "time goes backwards at data row 11"),
        "truncated-to-nothing": (_cut(data, 150, bad_json), "no complete message could be recovered"),
        "bad-map": (write_csv(simple_frame(0.5), tmp / "ok.csv"), "not a canonical channel"),
        "wrong-unit": (_wrong_unit(tmp), "declares unit 'm/s' (a velocity), but it must be a temperature"),
        "undecodable": (_raw_mcap(tmp / "u.mcap", _undecodable()), "cannot be decoded as JSON"),
        "duplicate-log-time": (_raw_mcap(tmp / "d.mcap", _duplicated()), "two messages with the same log_time"),
        "no-usable-corner": (write_csv(simple_frame(0.5).assign(
            tread_temp_FL=np.nan, tread_temp_FR=np.nan, tread_temp_RL=np.nan, tread_temp_RR=np.nan),
            tmp / "dead.csv"), "no corner is usable"),
    }


def _wrong_unit(tmp: Path) -> Path:
    """A MoTeC export whose units row says the FL tread temperature is in m/s."""
    path = write_motec_csv(simple_frame(0.5), tmp / "motec.csv")
    lines = path.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith('"Time"'))
    j = lines[i].split('","').index("Tyre Temp FL Centre")
    units = lines[i + 1].split('","')
    units[j] = "m/s"
    lines[i + 1] = '","'.join(units)
    path.write_text("\n".join(lines) + "\n")
    return path


def _undecodable() -> list:
    msgs = _frame_messages(simple_frame(0.5))
    msgs[7] = (msgs[7][0], msgs[7][1], b"{garbage")
    return msgs


def _duplicated() -> list:
    msgs = _frame_messages(simple_frame(0.5))
    return msgs + [msgs[0]]


def _cut(data: bytes, n: int, path: Path) -> Path:
    path.write_bytes(data[:n])
    return path


@pytest.mark.parametrize("case", ["missing", "empty", "not-mcap-csv", "channel-missing", "kelvin", "timestamps",
                                  "truncated-to-nothing", "bad-map", "wrong-unit", "undecodable",
                                  "duplicate-log-time", "no-usable-corner"])
def test_bad_input_exits_2_with_a_short_message(case: str, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path, phrase = _bad_files(tmp_path)[case]
    argv = ["inspect", str(path)]
    if case == "bad-map":
        m = tmp_path / "bad.yaml"
        m.write_text("channels:\n  sped: {column: x}\n")
        argv += ["--map", str(m)]
    code, out, err = run(argv, capsys)
    assert code == 2
    assert phrase in err
    assert err.startswith("error:")
    assert len(err.strip().splitlines()) <= 2
    assert "Traceback" not in err + out


def test_console_script_in_a_subprocess(tmp_path: Path) -> None:
    """The real entry point: exit code 2, a short message, no traceback."""
    code = "from tyrefit.cli import main; main()"
    bad = subprocess.run([sys.executable, "-c", code, "inspect", str(tmp_path / "nope.mcap")],
                         capture_output=True, text=True, cwd=REPO)
    assert bad.returncode == 2
    assert "no such file" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) <= 2
    ok = subprocess.run([sys.executable, "-c", code, "inspect", "telemetry/lap.mcap", "--json"],
                        capture_output=True, text=True, cwd=REPO)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["format"] == "mcap/json"


def test_shipped_samples_load(capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("lap.csv", "lap.mcap", "stint_5laps.mcap", "mystery_5laps.mcap"):
        path = REPO / "telemetry" / name
        assert path.stat().st_size < 5_000_000
        code, out, err = run(["inspect", str(path), "--json"], capsys)
        assert code == 0, err
        rep = json.loads(out)
        assert rep["grid_rate_hz"] == 100 and rep["warnings"] == []
        assert len(rep["laps"]) == (1 if name.startswith("lap") else 5)
