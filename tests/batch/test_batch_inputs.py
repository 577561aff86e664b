"""What batch reads and rereads: entries it skips are listed with the reason, its own results table in the
input folder is never an input on a rerun, a deleted parameter file is refitted and written again, and a
damaged manifest entry is named."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
import yaml

from tyrefit.batch import run_batch
from tyrefit.batch.inputs import collect_inputs, load_manifest
from tyrefit.exceptions import OutputError, TyrefitError
from tyrefit.report import terminal

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """The first 20 s of the bundled lap as CSV (quick to fit)."""
    import pandas as pd

    root = tmp_path_factory.mktemp("rec")
    text = (REPO / "telemetry" / "lap.csv").read_text().splitlines(keepends=True)
    comments = [ln for ln in text if ln.startswith("#")]
    frame = pd.read_csv(REPO / "telemetry" / "lap.csv", comment="#")
    short = frame[frame["time"] <= frame["time"].iloc[0] + 20.0]
    (root / "a.csv").write_text("".join(comments) + short.to_csv(index=False))
    return root / "a.csv"


def _folder(tmp_path: Path, recording: Path) -> Path:
    runs = tmp_path / "runs"
    runs.mkdir()
    shutil.copy(recording, runs / "a.csv")
    os.mkfifo(runs / "pipe.csv")
    os.symlink(runs / "loop2.mcap", runs / "loop.mcap")
    os.symlink(runs / "loop.mcap", runs / "loop2.mcap")
    os.symlink(runs / "gone.mcap", runs / "dangling.mcap")
    (runs / "sub.mcap").mkdir()
    (runs / "notes.txt").write_text("not telemetry, not listed")
    return runs


def test_skipped_entries_are_listed_with_the_reason(tmp_path, recording):
    runs = _folder(tmp_path, recording)
    files, skipped = collect_inputs([str(runs)])
    assert [f.name for f in files] == ["a.csv"]
    assert {Path(s["path"]).name: s["why"] for s in skipped} == {
        "dangling.mcap": "a dangling symbolic link", "loop.mcap": "a symbolic link loop",
        "loop2.mcap": "a symbolic link loop", "pipe.csv": "a named pipe (FIFO), not a regular file",
        "sub.mcap": "a folder (subfolders are not searched: name it, or use a pattern like 'DIR/**/*.mcap')"}
    os.unlink(runs / "a.csv")
    with pytest.raises(TyrefitError, match=r"no telemetry file given \(skipped 5: "):
        collect_inputs([str(runs)])


def test_a_rerun_into_the_input_folder_skips_its_own_table_and_restores_a_deleted_params_file(
        tmp_path, recording, capsys):
    runs = _folder(tmp_path, recording)
    first = run_batch([str(runs)], runs, workers=1, processes=False)
    assert (first.recordings, first.fitted, first.failed) == (1, 1, 0)
    assert len(first.skipped) == 5 and (runs / "results.csv").is_file()
    params = runs / "params" / "a.csv.params.yaml"
    kept = run_batch([str(runs)], runs, workers=1, processes=False)
    assert (kept.recordings, kept.fitted, kept.resumed, kept.failed) == (1, 0, 1, 0)
    assert {"path": str(runs / "results.csv"), "why": "the batch's own results table (in the -o folder), not a "
                                                       "recording"} in kept.skipped
    text = params.read_text()
    params.unlink()
    again = run_batch([str(runs)], runs, workers=1, processes=False)
    assert (again.recordings, again.fitted, again.resumed, again.failed) == (1, 1, 0, 0)
    assert yaml.safe_load(params.read_text())["corners"] == yaml.safe_load(text)["corners"]  # refitted alike
    con = terminal.Console(width=200, record=True)
    terminal.batch(con, again.to_dict())
    shown = con.export_text()
    assert "skipped: " + str(runs / "pipe.csv") + ": a named pipe (FIFO), not a regular file" in shown
    assert "1 recordings: 1 fitted, 0 unchanged since the last run (kept), 0 failed, 6 skipped" in shown


@pytest.mark.parametrize("entry, why", [
    ("text", "a str, not a mapping"),
    ({"sha256": "ab", "options_key": "k", "status": "ok", "rows": "oops"}, "rows is a str, not a list of rows"),
    ({"sha256": "ab", "options_key": "k", "status": "ok", "rows": [1]}, "rows is a list, not a list of rows"),
    ({"sha256": 5, "options_key": "k", "status": "ok", "rows": []}, "sha256 is not a text"),
])
def test_a_damaged_manifest_entry_is_named(tmp_path, entry, why):
    (tmp_path / "manifest.json").write_text(json.dumps({"version": 1, "recordings": {"/r/a.csv": entry}}))
    with pytest.raises(OutputError, match=f"the entry of '/r/a.csv' is damaged \\({why}\\); delete the manifest"):
        load_manifest(tmp_path)
