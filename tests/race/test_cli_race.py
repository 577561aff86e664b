"""tyrefit race / tyrefit strategy: outputs, progress-free runs, and clear errors (exit code 2)."""

from __future__ import annotations

import pytest
import yaml

from tyrefit.cli import main


@pytest.fixture(autouse=True)
def quick_compile(monkeypatch):
    monkeypatch.setenv("TYREFIT_RACE_OPT", "-O0")


def _run(args):
    with pytest.raises(SystemExit) as exc:
        main(args)
    return exc.value.code


def test_race_command_writes_results(fitted_params, tmp_path, capsys):
    out = tmp_path / "race"
    main(["race", "--params", str(fitted_params), "--laps", "2", "--grid", "50", "--no-wear", "--check", "2",
          "-o", str(out)])
    text = capsys.readouterr().out
    assert "fastest lap" in text and "81.08" in text and "friction-ellipse" in text
    for name in ("laps.csv", "race.yaml", "traces.csv", "temperatures.png", "lap_times.png", "speed.png", "wear.png"):
        assert (out / name).is_file(), name
    doc = yaml.safe_load((out / "race.yaml").read_text())
    assert doc["race"]["wear"] is False and len(doc["laps"]) == 2 and "check" in doc
    assert "car: tyrefit sample car (none recorded) (combined slip similarity)" in text
    assert doc["car"]["source"] == "tyrefit sample car (none recorded)" and doc["car"]["differs_in"] == []


def test_race_refuses_a_car_whose_slip_law_it_cannot_invert(fitted_params, tmp_path, capsys):
    from tyrefit.vehicle import sample_car_path

    car = tmp_path / "ellipse.yaml"
    car.write_text(sample_car_path().read_text().replace("combined_slip: similarity", "combined_slip: ellipse"))
    assert _run(["race", "--params", str(fitted_params), "--car", str(car), "-o", str(tmp_path / "x")]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert ("error: the car's tyre uses combined_slip: ellipse, but the race optimiser has a smooth slip inverse "
            "only for similarity") in err and "Traceback" not in err


def test_strategy_command(fitted_params, tmp_path, capsys):
    out = tmp_path / "strat"
    main(["strategy", "--params", str(fitted_params), "--race-laps", "2", "--compound", "supersoft",
          "--grid", "50", "--wear-scale", "4", "--max-stops", "1", "--pit-loss", "5", "--workers", "1",
          "-o", str(out)])
    text = " ".join(capsys.readouterr().out.split())  # rich wraps to the terminal's width
    assert "best:" in text and "sensitivity" in text
    assert "stints solved (adaptive): 2 (3 laps) on 1 worker(s)" in text and "supersoft 1-2; settled" in text
    for name in ("stints.csv", "plans.csv", "sensitivity.csv", "strategy.yaml", "strategy.png"):
        assert (out / name).is_file(), name
    doc = yaml.safe_load((out / "strategy.yaml").read_text())
    assert sum(n for _, n in doc["best"]["stints"]) == 2
    assert doc["stint_search"]["settled"] is True and doc["stint_search"]["solved"] == {"supersoft": [1, 2]}


@pytest.mark.parametrize("extra, message", [
    (["--lengths", "0-3"], "laps are numbered from 1"),
    (["--lengths", "2,9"], "stint lengths must be from 1 to 4 (the race's laps), got 9"),
    (["--tolerance", "-1"], "tolerance must be a number of seconds >= 0"),
    (["--max-stops", "-1"], "largest number of stops must be a whole number from 0 to 3, got -1"),
    (["--max-stops", "4"], "from 0 to 3, got 4: a 4-lap race has at most 3 (each stint runs a lap or more)"),
    (["--race-laps", "1000000000"], "got 1000000000 (a race of more laps is not a race"),
    (["--lengths", "1-5000"], "got 5, 6, 7, 8, 9, … (4996 in all)"),
    (["--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
])
def test_strategy_bad_input(fitted_params, tmp_path, capsys, extra, message):
    code = _run(["strategy", "--params", str(fitted_params), "--race-laps", "4", "-o", str(tmp_path / "x"), *extra])
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize("extra, message", [
    (["--compound", "hypersoft"], "unknown compound 'hypersoft'"),
    (["--laps", "0"], "the race needs a whole number of laps from 1 to 200, got 0"),
    (["--laps", "100000"], "got 100000 (a race of more laps is not a race"),
    (["--check", "-1"], "--check -1: give 0 (no check) or a refinement from 1 to 20"),
    (["--grid", "0.01"], "grid step"),
    (["--wear-scale", "-2"], "wear scale"),
])
def test_race_bad_input(fitted_params, tmp_path, capsys, extra, message):
    code = _run(["race", "--params", str(fitted_params), "-o", str(tmp_path / "x"), *extra])
    assert code == 2
    assert message in capsys.readouterr().err


def test_race_bad_params_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema: {name: something-else, version: 1}\n")
    assert _run(["race", "--params", str(bad), "-o", str(tmp_path / "x")]) == 2
    assert "not a tyrefit parameter file" in capsys.readouterr().err
    assert _run(["race", "--params", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "x")]) == 2
    assert "not found" in capsys.readouterr().err
