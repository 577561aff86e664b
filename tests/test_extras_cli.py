"""A command whose optional extra is missing names the extra to install, in one line, with exit code 2.

Each test hides the extra's modules through ``sys.modules`` (an entry of None makes ``import`` fail as if
the package were not installed) and runs the command as a user would.  The export extra is checked in
tests/export/test_export_cli.py, the live extra in tests/live/test_foxglove.py and the iRacing reader in
tests/io/test_iracing.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tyrefit.cli import main

from tests.support.cli import one_line
from tests.support.cli import run as run_cli

ROOT = Path(__file__).resolve().parents[1]
F1_CAPTURE = ROOT / "telemetry" / "real" / "f1_25_race_start.mcap"
LAP = ROOT / "telemetry" / "lap.mcap"


def run(args, capsys) -> tuple[int, str]:
    """The command's exit code and its one line of error."""
    code, _, err = run_cli(args, capsys)
    return code, one_line(err)


def hide(monkeypatch, *modules: str) -> None:
    for name in modules:
        monkeypatch.setitem(sys.modules, name, None)


def test_an_f1_capture_without_the_games_extra(capsys, monkeypatch):
    hide(monkeypatch, "f1", "f1.packets")
    code, line = run(["inspect", F1_CAPTURE], capsys)
    assert code == 2
    assert line == ("error: reading F1 UDP packets needs the optional package 'f1-packets', which is not "
                    "installed; install it with: pip install 'tyrefit[games]'")


@pytest.mark.parametrize("module", ["distributed", "pyarrow"])
def test_batch_without_the_batch_extra_names_it_before_any_work(tmp_path, capsys, monkeypatch, module):
    hide(monkeypatch, module)
    code, line = run(["batch", LAP, "-o", tmp_path / "season"], capsys)
    assert code == 2 and line.startswith("error: ") and line.endswith("install it with: pip install 'tyrefit[batch]'")
    assert f"the optional package {module!r}, which is not installed" in line
    assert not (tmp_path / "season").exists()


def test_a_parquet_trend_table_without_pyarrow_points_to_the_csv(tmp_path, capsys, monkeypatch):
    table = tmp_path / "results.parquet"
    table.write_bytes(b"PAR1")
    hide(monkeypatch, "pyarrow")
    code, line = run(["trend", table], capsys)
    assert code == 2
    assert line == ("error: reading a parquet results table (or give its results.csv) needs the optional package "
                    "'pyarrow', which is not installed; install it with: pip install 'tyrefit[batch]'")


def test_a_strategy_search_without_dask_names_the_batch_extra(tmp_path, capsys, monkeypatch):
    params = tmp_path / "p.yaml"
    code = main_fit(params)
    assert code == 0
    capsys.readouterr()  # the fit's own table
    hide(monkeypatch, "distributed")
    code, out, err = run_cli(["strategy", "--params", params, "--race-laps", "3", "-o", tmp_path / "strategy"],
                             capsys)
    assert code == 2 and one_line(err).endswith("pip install 'tyrefit[batch]'") and not out.strip(), (out, err)
    assert not (tmp_path / "strategy").exists()


def main_fit(out: Path) -> int:
    """Fit the bundled lap into ``out`` (the strategy's parameter file)."""
    try:
        main(["fit", str(LAP), "-o", str(out)])
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    return 0
