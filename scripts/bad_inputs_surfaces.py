"""Bad-input cases: batch, trend, games and recorders, car files, race and strategy arguments. Loaded by make_bad_inputs.py."""

from __future__ import annotations

import importlib.util
import json
import os
import random
import struct
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
SAMPLE_CAR = REPO / "tyrefit" / "data" / "cars" / "sample_car.yaml"
#: an address of TEST-NET-2 (RFC 5737): never an interface of the machine running the corpus
NOT_LOCAL = "198.51.100.77"
CORNERS = ("FL", "FR", "RL", "RR")


def _car(folder: Path, *, tyre: str | None = None, replace: tuple[str, str] | None = None) -> None:
    """The sample car, with its tyre block replaced by ``tyre`` or one line replaced."""
    text = SAMPLE_CAR.read_text(encoding="utf-8")
    if tyre is not None:
        text = text.split("\ntyre:")[0] + "\ntyre:\n" + tyre
    if replace is not None:
        if replace[0] not in text:
            raise ValueError(f"the sample car has no {replace[0]!r}")
        text = text.replace(*replace)
    (folder / "car.yaml").write_text(text, encoding="utf-8")


def _mf(c: str, e: str) -> str:
    return f"  B_lateral: 10 1/rad\n  B_longitudinal: 12\n  C: {c}\n  E: {e}\n"


def _trend_table(folder: Path, change=None, name: str = "t.csv") -> None:
    """Six recordings x four corners of a valid results table (p1 0.73 +- 1e-3), changed by ``change``."""
    rng = np.random.default_rng(0)
    rows = [{"path": f"/season/r{i}.mcap", "recording": f"r{i}.mcap", "corner": c, "status": "ok",
             "p1": 0.73 + rng.normal(0, 1e-3), "p1_stderr": 1e-3, "p2": 0.006, "p2_stderr": 1e-4, "p3": 250.0,
             "p3_stderr": 1.0, "track": "Catalunya", "date": f"2026-05-0{i + 1}"} for i in range(6) for c in CORNERS]
    df = pd.DataFrame(rows)
    out = change(df) if change else None
    (out if out is not None else df).to_csv(folder / name, index=False)


def _set(column: str, value, rows=slice(None)):
    def change(df):
        if isinstance(value, str):
            df[column] = df[column].astype(object)
        df.loc[df.index[rows], column] = value
    return change


def _captures(folder: Path) -> None:
    """200 random datagrams of Forza's and other lengths, as a Forza and as an F1 capture (seeded)."""
    from tyrefit.io.games import f1_capture, forza
    from tyrefit.io.games.capture import write_capture

    rng = random.Random(1)
    datagrams = [(i * 10_000_000, rng.randbytes(rng.choice((311, 324, 331, 1347, 200)))) for i in range(200)]
    write_capture(folder / "forza.mcap", datagrams, forza.FORMAT)
    write_capture(folder / "f1.mcap", datagrams, f1_capture.F1)


def _ibt_writer():
    spec = importlib.util.spec_from_file_location("ibt_files", REPO / "tests" / "io" / "test_iracing.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.write_ibt


def _absurd_count_ibt(folder: Path) -> None:
    """An iRacing file whose fourth variable (Speed) declares 2^28 values per row."""
    path = _ibt_writer()(folder / "run.ibt", n=50)
    data = bytearray(path.read_bytes())
    var_headers, size, count_at = 144, 144, 8
    struct.pack_into("<i", data, var_headers + 3 * size + count_at, 2 ** 28)
    path.write_bytes(bytes(data))


def _three_laps(folder: Path, corpus) -> None:
    """The short CSV cut into laps of 10 s: laps 2 and 3 complete (their start and end are seen)."""
    comments, frame = corpus._csv_parts(folder.parent / "base" / "short.csv")
    frame["lap"] = 1 + (frame["time"] - frame["time"].iloc[0]) // 10.0
    corpus._write_csv(folder / "t.csv", comments, frame)


def _batch_folder(folder: Path, corpus, *, good: bool = True) -> None:
    runs = folder / "runs"
    runs.mkdir()
    if good:
        (runs / "a.csv").write_bytes((folder.parent / "base" / "short.csv").read_bytes())
    os.mkfifo(runs / "pipe.csv")
    os.symlink(runs / "loop2.mcap", runs / "loop.mcap")
    os.symlink(runs / "loop.mcap", runs / "loop2.mcap")


def _manifest(folder: Path, entry) -> None:
    out = folder / "out"
    out.mkdir()
    path = os.path.realpath(folder.parent / "base" / "short.csv")
    (out / "manifest.json").write_text(json.dumps({"version": 1, "tyrefit": "0.1.0", "recordings": {path: entry}}))


def cases(corpus) -> list:
    """(Case, setup) pairs; corpus is make_bad_inputs (corpus.Case, corpus._text, ...)."""
    Case = corpus.Case
    S, G = "{base}/short.csv", "{base}/good.yaml"
    out: list = []

    def add(name, kind, args, code, fragment, setup=None):
        out.append((Case(name, kind, args, code, fragment), setup))

    # --- race and strategy arguments: ranges checked before any work
    strategy = ["strategy", "--params", G, "-o", "{d}/out"]
    add("strategy_race_laps_huge", "race", [*strategy, "--race-laps", "1000000000"], 2,
        "the race needs a whole number of laps from 1 to 200, got 1000000000 (a race of more laps is not a race")
    add("strategy_max_stops_huge", "race", [*strategy, "--race-laps", "10", "--max-stops", "1000000"], 2,
        "from 0 to 9, got 1000000: a 10-lap race has at most 9 (each stint runs a lap or more)")
    add("strategy_max_stops_over_limit", "race", [*strategy, "--race-laps", "66", "--max-stops", "11"], 2,
        "from 0 to 10, got 11: more than 10 stops is not a race plan")
    add("strategy_lengths_beyond_race", "race", [*strategy, "--race-laps", "10", "--lengths", "1-5000"], 2,
        "stint lengths must be from 1 to 10 (the race's laps), got 11, 12, 13, 14, 15, … (4990 in all)")
    add("strategy_grid_zero", "race", [*strategy, "--race-laps", "10", "--grid", "0"], 2,
        "the grid step must be between 0.5 and 50 m, got 0.0")
    race = ["race", "--params", G, "-o", "{d}/out"]
    add("race_laps_huge", "race", [*race, "--laps", "100000"], 2,
        "the race needs a whole number of laps from 1 to 200, got 100000 (a race of more laps is not a race")
    add("race_check_negative", "race", [*race, "--check", "-1"], 2,
        "--check -1: give 0 (no check) or a refinement from 1 to 20")
    add("race_check_huge", "race", [*race, "--check", "100000"], 2, "--check 100000: give 0 (no check)")
    add("race_grid_huge", "race", [*race, "--grid", "1e9"], 2, "the grid step must be between 0.5 and 50 m")

    # --- recorders: ports and addresses (each refused before a socket is bound)
    rec = ["record", "f1", "-o", "{d}/x.mcap"]
    add("record_port_too_high", "games", [*rec, "--port", "70000"], 2, "--port 70000: give the UDP port the game "
        "sends to, from 1 to 65535")
    add("record_port_negative", "games", [*rec, "--port", "-1"], 2, "--port -1: give the UDP port")
    add("record_port_zero", "games", [*rec, "--port", "0"], 2, "(0 would listen on a random port the game does "
        "not know)")
    add("record_host_invalid", "games", [*rec, "--host", "256.1.1.1"], 2,
        "--host '256.1.1.1' is not a valid IPv4 address")
    add("record_from_invalid", "games", [*rec, "--from", "300.1.1.1"], 2,
        "--from '300.1.1.1' is not a valid IPv4 address")
    add("record_host_not_local", "games", [*rec, "--host", NOT_LOCAL, "--port", "47123"], 2,
        f"{NOT_LOCAL} is not an address of this machine")
    add("record_seconds_zero", "games", [*rec, "--seconds", "0"], 2, "--seconds 0: give a duration above 0 s")

    # --- game imports: datagrams that are not the game's, a damaged count
    add("import_forza_random_datagrams", "games", ["import", "forza", "{d}/forza.mcap", "-o", "{d}/out.mcap"], 2,
        "not a Forza capture: none of its", lambda d, ctx: _captures(d))
    add("import_f1_random_datagrams", "games", ["import", "f1", "{d}/f1.mcap", "-o", "{d}/out.mcap"], 2,
        "not an F1 capture: none of its 200 datagram(s) has an F1 packet header", lambda d, ctx: _captures(d))
    add("import_iracing_absurd_count", "games", ["import", "iracing", "{d}/run.ibt", "-o", "{d}/out.mcap"], 2,
        "the iRacing file is damaged: variable 'Speed' declares 268435456 value(s)",
        lambda d, ctx: _absurd_count_ibt(d))

    # --- car files (read before the telemetry: the accepted ones stop at the CSV's missing IMU channels)
    fit_car = ["fit", S, "--car", "{d}/car.yaml", "-o", "{d}/out.yaml"]
    add("car_mf_c_e_near_one", "car", fit_car, 2, "tyre.E: E=0.9999999999 with C=1.0000000001 puts the force peak",
        lambda d, ctx: _car(d, tyre=_mf("1.0000000001", "0.9999999999")))
    add("car_mf_edge_values_accepted", "car", fit_car, 2, "deriving the wheel inputs needs the lateral acceleration",
        lambda d, ctx: _car(d, tyre=_mf("1.9999999", "0.9999999999")))
    add("car_mf_e_minus_49", "car", fit_car, 2, "tyre.E: E=-49.0 with C=1.3 puts the force peak at B*slip = 0.5315, "
        "a stiffness ratio B*C of 0.6909, which must be from 1 to 10; with C=1.3, give E from -16.45 to 0.8088",
        lambda d, ctx: _car(d, tyre=_mf("1.3", "-49")))
    add("car_mf_b_lateral_too_small", "car", fit_car, 2, "tyre.B_lateral: 0.5 1/rad with C=1.3",
        lambda d, ctx: _car(d, tyre=_mf("1.3", "0").replace("B_lateral: 10", "B_lateral: 0.5")))
    add("car_power_in_watts", "car", fit_car, 2, "power: 700 W is out of range; it must be a power at the wheels "
        "from 1 kW to 10 MW", lambda d, ctx: _car(d, replace=("power: 700 kW", "power: 700")))
    derive = ["derive", S, "--car", str(SAMPLE_CAR), "-o", "{d}/out.mcap", "--imu-cutoff"]
    add("derive_imu_cutoff_zero", "car", [*derive, "0"], 2, "--imu-cutoff 0.0: give the low-pass cut-off of the "
        "IMU channels as a frequency above 0 Hz")
    add("derive_imu_cutoff_nan", "car", [*derive, "nan"], 2, "--imu-cutoff nan: give the low-pass cut-off")

    # --- trend tables
    def trend(name, change, code, fragment):
        add(name, "trend", ["trend", "{d}/t.csv"], code, fragment, lambda d, ctx: _trend_table(d, change))

    trend("trend_text_cell", _set("p1", "abc", [2]), 2, "results table row 3 (r0.mcap, RL): p1 holds 'abc', not a "
          "number")
    trend("trend_no_stderr", lambda df: df.drop(columns=["p2_stderr"]), 2, "(no column p2_stderr)")
    trend("trend_p1_huge", _set("p1", 1e308, [5]), 2, "results table row 6 (r1.mcap, FR): p1 = 1e+308 is outside "
          "the bounds of p1, [0, 1]")
    trend("trend_stderr_negative", _set("p3_stderr", -1.0, [0]), 2, "p3_stderr = -1 is not a standard error")
    trend("trend_stderr_zero", _set("p1_stderr", 0.0), 2, "p1_stderr = 0 is not a standard error")
    trend("trend_stderr_infinite", _set("p2_stderr", np.inf, [7]), 2, "row 8 (r1.mcap, RR): p2_stderr = inf is not "
          "a standard error")
    trend("trend_dates_invalid", _set("date", "yesterday", [0, 1, 2, 3]), 0, "4 row(s) have a date that is not a "
          "date ('yesterday'); the drift is tested against the recording order")
    trend("trend_rows_repeated", lambda df: pd.concat([df] * 3), 0, "48 row(s) repeat a recording and corner "
          "already in the table (e.g. /season/r0.mcap FL); each recording is counted once")
    add("trend_folder", "trend", ["trend", "{d}/season"], 2, "is a folder, not a results table; give the "
        "results.parquet that tyrefit batch wrote into it", lambda d, ctx: (d / "season").mkdir())

    # --- batch: checked before a cluster starts
    add("batch_map_missing", "batch", ["batch", S, "-o", "{d}/out", "--map", "{d}/none.yaml"], 2,
        "none.yaml' not found")
    add("batch_nothing_readable", "batch", ["batch", "{d}/runs", "-o", "{d}/out"], 2,
        "pipe.csv: a named pipe (FIFO), not a regular file)",
        lambda d, ctx: _batch_folder(d, corpus, good=False))
    add("batch_manifest_rows_text", "batch", ["batch", S, "-o", "{d}/out"], 2, "is damaged (rows is a str, not a list "
        "of rows); delete the manifest", lambda d, ctx: _manifest(d, {"sha256": "ab", "options_key": "k",
                                                                       "status": "ok", "rows": "oops"}))
    add("batch_results_is_folder", "batch", ["batch", S, "-o", "{d}/out"], 2, "out/results.parquet' is a folder "
        "where tyrefit writes its file results.parquet; move that folder away",
        lambda d, ctx: (d / "out" / "results.parquet").mkdir(parents=True))
    add("batch_params_file_is_folder", "batch", ["batch", S, "-o", "{d}/out"], 2, "short.csv.params.yaml' is a "
        "folder where tyrefit writes its file short.csv.params.yaml",
        lambda d, ctx: (d / "out" / "params" / "short.csv.params.yaml").mkdir(parents=True))

    # --- outputs found before the work, held-out laps
    diag = ["diagnose", S, "--params", G, "--no-stability", "--discover"]
    add("discover_folder_link_loop", "output", [*diag, "{d}/loop"], 2, "loop' is a symbolic link that leads to no "
        "folder", lambda d, ctx: (os.symlink(d / "loop2", d / "loop"),
                                                     os.symlink(d / "loop", d / "loop2")))
    add("discover_file_is_folder", "output", [*diag, "{d}/found"], 2, "discovered.py' is a folder where tyrefit "
        "writes its file discovered.py", lambda d, ctx: (d / "found" / "discovered.py").mkdir(parents=True))
    add("race_output_entry_is_folder", "output", [*race], 2, "out/race.yaml' is a folder where tyrefit writes its "
        "file race.yaml", lambda d, ctx: (d / "out" / "race.yaml").mkdir(parents=True))
    add("discover_holdout_every_lap", "usage", ["diagnose", "{d}/t.csv", "--params", G, "--discover", "{d}/found",
                                                "--holdout-laps", "1-3"], 2,
        "--holdout-laps 1, 2, 3: no lap is left to fit", lambda d, ctx: _three_laps(d, corpus))
    add("compare_holdout_every_lap", "usage", ["compare", G, G, "--data", S, "--holdout-laps", "1"], 2,
        "holds out every lap of")
    return out
