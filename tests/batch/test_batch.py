"""tyrefit batch in process: rows against tyrefit.fit and the generator's truth, failures, resume, inputs, CLI."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

import tyrefit
from tyrefit import params as P
from tyrefit.batch import TaskOptions, expand_inputs, run_batch
from tyrefit.exceptions import TyrefitError
from tyrefit.io.schema import CORNERS

from .util import run_cli

META = {"track": "Catalunya", "date": "2026-03-01T14:00:00Z", "compound": "C3", "session": "FP2", "car": "T1"}


@pytest.fixture(scope="module")
def season(tmp_path_factory):
    """Two synthetic 1-lap recordings (one carrying metadata), and one file that is not telemetry."""
    from tyrefit.synth.generator import generate

    root = tmp_path_factory.mktemp("season")
    a, b = generate(1, seed=31), generate(1, seed=32, ambient_temp=18.0, track_temp=29.0)
    a.write(root / "a.mcap", provenance=META, truth_file=False)
    b.write(root / "b.csv", truth_file=False)
    (root / "bad.csv").write_text("this,is\nnot,telemetry\n")
    (root / "sub").mkdir()
    shutil.copy(root / "a.mcap", root / "sub" / "copy.mcap")
    return root, {"a.mcap": a, "b.csv": b}


def _batch(root, out, **kw):
    return run_batch([str(root)], out, workers=1, processes=False, **kw)


def test_rows_equal_fit_and_recover_truth(season, tmp_path):
    root, syn = season
    ticks: list[dict] = []
    res = _batch(root, tmp_path / "out", progress=ticks.append)
    assert ticks[0] == {"done": 0, "failed": 0, "running": 0, "total": 3}
    assert ticks[-1] == {"done": 2, "failed": 1, "running": 0, "total": 3}
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    # the folder expanded to its three files (not sub/); one row per recording x corner, one for the bad file
    assert sorted(df["recording"].unique()) == ["a.mcap", "b.csv", "bad.csv"]
    assert res.recordings == 3 and res.failed == 1 and res.fitted == 3 and res.resumed == 0
    for name, s in syn.items():
        rows = df[df["recording"] == name].set_index("corner")
        assert sorted(rows.index) == list(CORNERS) and (rows["status"] == "ok").all()
        ref = tyrefit.fit(tyrefit.load(root / name))
        pf = P.load(tmp_path / "out" / rows["params_file"].iloc[0])
        for c in CORNERS:
            for p in ("p1", "p2", "p3"):
                assert rows.loc[c, p] == pytest.approx(ref[c].params[p].value, rel=1e-9)
                se = ref[c].params[p].stderr  # None where not estimable (a parameter at its bound)
                assert (pd.isna(rows.loc[c, f"{p}_stderr"]) if se is None else
                        rows.loc[c, f"{p}_stderr"] == pytest.approx(se, rel=1e-6))
                assert pf.parameters(c)[p].value == pytest.approx(rows.loc[c, p], rel=1e-12)
            truth = s.truth["parameters"][c]
            assert abs(rows.loc[c, "p1"] - truth["p1"]) < 5 * rows.loc[c, "p1_stderr"] + 1e-3 * truth["p1"]
            assert rows.loc[c, "rmse_C"] == pytest.approx(ref[c].rmse, rel=1e-9)
            assert bool(rows.loc[c, "converged"]) and rows.loc[c, "laps_used"] == "1"
        assert rows["ambient_temp_C"].iloc[0] == pytest.approx(s.truth["ambient_temp_C"], abs=0.01)
        assert rows["track_temp_C"].iloc[0] == pytest.approx(s.truth["track_temp_C"], abs=0.01)
        assert rows["sha256"].iloc[0] == tyrefit.load(root / name).meta.sha256
    a = df[df["recording"] == "a.mcap"].iloc[0]
    assert {k: a[k] for k in META} == {k: str(v) for k, v in META.items()}
    assert pd.isna(df[df["recording"] == "b.csv"]["track"]).all()
    bad = df[df["recording"] == "bad.csv"]
    assert len(bad) == 1 and bad["status"].iloc[0] == "failed" and "time" in bad["error"].iloc[0]
    csv = pd.read_csv(tmp_path / "out" / "results.csv")
    assert np.allclose(csv["p1"].to_numpy(float), df["p1"].to_numpy(float), equal_nan=True, rtol=1e-12)
    assert not [p for p in (tmp_path / "out").rglob("*") if p.name.startswith(".")]  # no temporary left


def test_second_run_resumes_and_refits_what_changed(season, tmp_path):
    root, syn = season
    work = tmp_path / "in"
    shutil.copytree(root, work, ignore=shutil.ignore_patterns("sub"))
    out = tmp_path / "out"
    first = pd.read_parquet(_batch(work, out).folder + "/results.parquet")
    again = _batch(work, out)
    assert again.resumed == 2 and again.fitted == 1  # the failed one is tried again, the others kept
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet").drop(columns="seconds"),
                                  first.drop(columns="seconds"))
    syn["b.csv"].write(work / "a.mcap", truth_file=False)  # a.mcap's bytes change
    changed = _batch(work, out)
    assert changed.resumed == 1 and changed.fitted == 2
    df = pd.read_parquet(out / "results.parquet")
    b, a = (df[df["recording"] == n].set_index("corner") for n in ("b.csv", "a.mcap"))
    assert np.allclose(a["p1"], b["p1"], rtol=1e-9) and pd.isna(a["track"]).all()
    options = _batch(work, out, options=TaskOptions(channel_map="canonical"))
    assert options.resumed == 0 and options.fitted == 3


def test_inputs_expand_folders_and_patterns(season):
    root, _ = season
    assert [p.name for p in expand_inputs([str(root)])] == ["a.mcap", "b.csv", "bad.csv"]
    assert [p.name for p in expand_inputs([str(root / "*.mcap"), str(root / "a.mcap")])] == ["a.mcap"]
    assert [p.name for p in expand_inputs([str(root / "**" / "*.mcap")])] == ["a.mcap", "copy.mcap"]
    for spec, msg in ((root / "missing.mcap", "does not exist"), (root / "*.ld", "matches no file"),
                      (root / "sub" / "..", None)):
        if msg is None:
            continue
        with pytest.raises(TyrefitError, match=msg):
            expand_inputs([str(spec)])


def test_cli_exit_codes_and_trend(season, tmp_path, capsys):
    root, _ = season
    out = tmp_path / "cli"
    code, stdout, err = run_cli(["batch", str(root / "a.mcap"), str(root / "bad.csv"), "-o", str(out),
                                 "--workers", "1"], capsys)
    assert code == 1, err  # some failed
    assert "failed" in stdout and "bad.csv" in stdout and "Traceback" not in stdout + err
    code, stdout, err = run_cli(["batch", str(root / "a.mcap"), "-o", str(out), "--workers", "1"], capsys)
    assert code == 0 and "1 unchanged" in stdout, err
    code, stdout, err = run_cli(["batch", str(root / "nope.mcap"), "-o", str(out)], capsys)
    assert code == 2 and "does not exist" in err and "Traceback" not in err
    code, stdout, err = run_cli(["batch", str(root / "a.mcap"), "-o", str(root / "a.mcap")], capsys)
    assert code == 2 and "Traceback" not in err
    code, _, err = run_cli(["batch", str(root / "a.mcap"), "-o", str(tmp_path / "new"), "--scheduler",
                            "tcp://127.0.0.1:9"], capsys)
    assert code == 2 and "cannot reach the Dask scheduler" in err
    code, stdout, err = run_cli(["trend", str(out / "results.parquet"), "--by", "track_temp", "--report",
                                 str(tmp_path / "t.html")], capsys)
    assert code == 0, err
    html = (tmp_path / "t.html").read_text()
    assert html.startswith("<!doctype html>") and "data:image/png;base64," in html and "Catalunya" in html
    code, _, err = run_cli(["trend", str(out / "results.parquet"), "--by", "nosuch"], capsys)
    assert code == 2 and "no such column" in err
    code, _, err = run_cli(["trend", str(root / "a.mcap")], capsys)
    assert code == 2 and "results table" in err


def test_car_derives_the_missing_inputs_like_fit_car(tmp_path):
    """Recordings without wheel forces: without --car each is a failed row naming the missing
    channels; with it, the rows equal fitting the derived telemetry, and the car is in the resume key."""
    import warnings

    from tyrefit.derived_fit import motion_only
    from tyrefit.io import load, write_mcap
    from tyrefit.io.schema import DERIVE_INPUTS
    from tyrefit.synth.generator import generate
    from tyrefit.vehicle.carfile import load_car, sample_car_path
    from tyrefit.vehicle.derive import derive

    root = tmp_path / "logger"
    root.mkdir()
    generate(1, seed=41).write(tmp_path / "full.mcap", truth_file=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tel = motion_only(load(tmp_path / "full.mcap"))
    frame = tel.data.copy()
    for name in tel.measured.columns:
        frame[name] = frame[name].where(tel.measured[name])
    write_mcap(frame.reset_index(), root / "club.mcap")
    plain = _batch(root, tmp_path / "plain")
    assert plain.failed == 1 and "ChannelMissingError" in plain.rows[0]["error"] and "--map" in plain.rows[0]["error"]
    car = tmp_path / "car.yaml"
    shutil.copy(sample_car_path(), car)
    res = _batch(root, tmp_path / "out", options=TaskOptions(car=str(car)))
    assert res.failed == 0
    df = pd.read_parquet(tmp_path / "out" / "results.parquet").set_index("corner")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = tyrefit.fit(derive(load(root / "club.mcap", inputs=DERIVE_INPUTS), load_car(car)))
    for c in CORNERS:
        assert df.loc[c, "p1"] == pytest.approx(ref[c].params["p1"].value, rel=1e-9)
    # the parameter file keeps the car that derived its inputs, as tyrefit fit --car writes it
    import hashlib

    fitted = tyrefit.params.load(tmp_path / "out" / "params" / "club.mcap.params.yaml")
    assert fitted.car() == load_car(car)
    assert fitted.extras["car"]["sha256"] == hashlib.sha256(car.read_bytes()).hexdigest()
    assert "slip_angle_FL" in fitted.extras["car"]["derived_channels"]
    # the same car again: resumed; an edited car file: refitted
    assert _batch(root, tmp_path / "out", options=TaskOptions(car=str(car))).resumed == 1
    car.write_text(car.read_text() + "\n# edited\n")
    assert _batch(root, tmp_path / "out", options=TaskOptions(car=str(car))).resumed == 0
    with pytest.raises(TyrefitError, match="missing.yaml"):
        _batch(root, tmp_path / "x", options=TaskOptions(car=str(tmp_path / "missing.yaml")))
