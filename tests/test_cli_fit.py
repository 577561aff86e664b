"""CLI fit / simulate / synth / diagnose / compare: exit codes, files written, messages."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tyrefit import params as P
from tests.support.cli import run

REPO = Path(__file__).resolve().parents[1]


def test_fit_writes_loadable_parameters_and_plots(synth_cache, tmp_path, capsys):
    path, syn = synth_cache(1, seed=21)
    out = tmp_path / "p.yaml"
    code, stdout, err = run(["fit", str(path), "-o", str(out), "--plot", str(tmp_path / "plots")], capsys)
    assert code == 0, err
    assert "p1" in stdout and "converged yes" in stdout
    pf = P.load(out)
    assert sorted(pf.corners) == ["FL", "FR", "RL", "RR"]
    data = yaml.safe_load(out.read_text())
    assert data["provenance"]["inputs"][0]["sha256"] == __import__("hashlib").sha256(path.read_bytes()).hexdigest()
    assert data["corners"]["FL"]["fit"]["converged"] is True
    assert data["model"]["terms"] == ["friction", "convection", "track_conduction", "tread_carcass", "deflection"]
    for c in ("FL", "FR", "RL", "RR"):
        assert (tmp_path / "plots" / f"fit_{c}.png").stat().st_size > 10_000


def test_fit_options_corners_laps_fix(synth_cache, tmp_path, capsys):
    path, _ = synth_cache(3, seed=1)
    out = tmp_path / "p.yaml"
    code, stdout, err = run(["fit", str(path), "--corners", "FL,RR", "--laps", "2-3", "--fix", "p2=0",
                             "-o", str(out)], capsys)
    assert code == 0, err
    data = yaml.safe_load(out.read_text())
    assert sorted(data["corners"]) == ["FL", "RR"]
    assert data["provenance"]["laps"] == [2, 3]
    assert data["corners"]["FL"]["parameters"]["p2"] == {**data["corners"]["FL"]["parameters"]["p2"],
                                                        "value": 0.0, "vary": False}
    assert sorted(data["corners"]["FL"]["fit"]["per_lap_rmse_C"]) == [2, 3]


def test_dead_sensor_corner_is_skipped_with_reason(synth_cache, tmp_path, capsys):
    from tyrefit.io import write_mcap
    from tyrefit.synth.generator import quantized

    _, syn = synth_cache(1, seed=22)
    frame = quantized(syn.frame)
    frame["tread_temp_RR"] = np.nan
    path = tmp_path / "dead.mcap"
    write_mcap(frame, path)
    out = tmp_path / "p.yaml"
    code, stdout, err = run(["fit", str(path), "-o", str(out)], capsys)
    assert code == 0, err
    assert "RR skipped" in stdout and "tread" in stdout
    assert "RR" in err  # the loader's warning is printed
    data = yaml.safe_load(out.read_text())
    assert sorted(data["corners"]) == ["FL", "FR", "RL"]
    assert "RR" in data["skipped"]


def test_fit_that_cannot_converge_exits_1_and_writes_nothing(synth_cache, tmp_path, capsys):
    path, _ = synth_cache(1, seed=21)
    out = tmp_path / "p.yaml"
    code, stdout, err = run(["fit", str(path), "--corners", "FL", "--max-evals", "1", "-o", str(out)], capsys)
    assert code == 1
    assert "did not converge for FL" in err and "no convergence within 1 evaluations" in err
    assert "Traceback" not in err
    assert not out.exists()
    code, stdout, err = run(["fit", str(path), "--corners", "FL", "--max-evals", "1", "--force", "-o", str(out)],
                            capsys)
    assert code == 0
    assert yaml.safe_load(out.read_text())["corners"]["FL"]["fit"]["converged"] is False


@pytest.mark.parametrize("args, phrase", [
    (["fit", "missing.mcap"], "no such file"),
    (["fit", "{lap}", "--laps", "3-1"], "--laps '3-1'"),
    (["fit", "{lap}", "--fix", "p2"], "--fix 'p2': use NAME=VALUE"),
    (["fit", "{lap}", "--fix", "p9=1"], "unknown parameter 'p9'"),
    (["fit", "{lap}", "--corners", "XX"], "unknown corner(s) XX"),
    (["fit", "{lap}", "--add", "brake_hat"], "did you mean brake_heat"),
    (["fit", "{lap}", "--laps", "7"], "lap(s) [7] not in"),
    (["simulate", "{lap}", "--params", "nope.yaml"], "parameter file 'nope.yaml' not found"),
    (["synth", "--laps", "1"], "needs -o FILE"),
])
def test_bad_input_exit_2_with_a_clear_message(args, phrase, capsys, synth_cache):
    path, _ = synth_cache(1, seed=21)
    args = [a.replace("{lap}", str(path)) for a in args]
    code, out, err = run(args, capsys)
    assert code == 2, (args, err)
    assert phrase in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 2


def test_simulate_replays_on_a_held_out_lap(synth_cache, tmp_path, capsys):
    fit_path, _ = synth_cache(1, seed=21)
    other, _ = synth_cache(1, seed=23)
    out = tmp_path / "p.yaml"
    assert run(["fit", str(fit_path), "-o", str(out)], capsys)[0] == 0
    code, stdout, err = run(["simulate", str(other), "--params", str(out), "--json"], capsys)
    assert code == 0, err
    rows = json.loads(stdout)
    for c in ("FL", "FR", "RL", "RR"):
        assert abs(rows[c]["fit"]["rmse_C"] - 0.5) < 0.05  # same car, same physics: the noise
        assert rows[c]["initial"] == "estimated"  # another recording: the fitted state does not apply


def test_diagnose_and_compare_json_contract(synth_cache, tmp_path, capsys):
    path, _ = synth_cache(3, seed=1, effects={"sensor_offset": None})
    base, ext = tmp_path / "b.yaml", tmp_path / "e.yaml"
    assert run(["fit", str(path), "--laps", "1-2", "-o", str(base)], capsys)[0] == 0
    assert run(["fit", str(path), "--laps", "1-2", "--add", "sensor_offset", "-o", str(ext)], capsys)[0] == 0
    js = tmp_path / "d.json"
    code, out, err = run(["diagnose", str(path), "--params", str(base), "--corners", "FL", "--no-stability",
                          "--json", str(js), "--report", str(tmp_path / "d.html")], capsys)
    assert code == 0, err
    d = json.loads(js.read_text())["corners"]["FL"]
    for key in ("rmse_C", "whiteness_p", "repeatability", "missing_effect", "candidates"):
        assert key in d
    assert d["missing_effect"] is True
    assert d["candidates"][0]["name"] == "sensor_offset"
    assert {"name", "predicted_rmse_C", "p_value"} <= set(d["candidates"][0])
    html = (tmp_path / "d.html").read_text()
    assert "data:image/png;base64," in html and "What to try next" in html
    code, out, err = run(["compare", str(base), str(ext), "--data", str(path), "--holdout-laps", "3",
                          "--corners", "FL", "--json"], capsys)
    assert code == 0, err
    cmp_ = json.loads(out)["FL"]
    before, after = cmp_["models"]
    assert after["rmse_holdout"] < before["rmse_holdout"] and after["bic"] < before["bic"]
    assert "pays for itself" in cmp_["verdict"]
    assert "sensor_offset" in after["new_parameters"]


def test_compare_calls_out_a_term_that_does_not_pay(synth_cache, tmp_path, capsys):
    path, _ = synth_cache(3, seed=2)
    base, ext = tmp_path / "b.yaml", tmp_path / "e.yaml"
    assert run(["fit", str(path), "--laps", "1-2", "--corners", "RL", "-o", str(base)], capsys)[0] == 0
    assert run(["fit", str(path), "--laps", "1-2", "--corners", "RL", "--add", "radiation", "-o", str(ext)],
               capsys)[0] == 0
    code, out, err = run(["compare", str(base), str(ext), "--data", str(path), "--holdout-laps", "3", "--json"],
                         capsys)
    assert code == 0, err
    assert "does NOT pay for itself" in json.loads(out)["RL"]["verdict"]


def test_synth_prints_f1_like_figures(tmp_path, capsys):
    code, out, err = run(["synth", "--laps", "1", "--seed", "5", "-o", str(tmp_path / "s.mcap")], capsys)
    assert code == 0, err
    assert (tmp_path / "s.mcap.truth.yaml").exists()
    truth = yaml.safe_load((tmp_path / "s.mcap.truth.yaml").read_text())
    f = truth["figures"]
    assert 75 <= f["lap_times_s"][0] <= 85
    assert 3.0 <= f["peak_lateral_g"] <= 5.5
    for c in ("FL", "FR", "RL", "RR"):
        lo, hi = f["fz_range_N"][c]
        assert 200 < lo < 2500 and 6000 < hi < 12000
    code, out, err = run(["synth", "--list-effects"], capsys)
    assert code == 0 and "sensor_lag" in out and "track_temp_profile" in out


def test_console_script_runs_the_readme_main_job(tmp_path):
    """The README's first command, minus the install: the console entry point on the bundled lap."""
    proc = subprocess.run([sys.executable, "-m", "tyrefit", "fit", str(REPO / "telemetry" / "lap.mcap"),
                           "-o", str(tmp_path / "lap.params.yaml")], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert P.load(tmp_path / "lap.params.yaml").corners["FL"].stats.converged is True


def test_help_lists_the_commands_in_the_order_of_the_work_and_flags_without_a_metavar(capsys):
    code, out, _ = run(["--help"], capsys)
    assert code == 0
    box = out[out.index("Commands"):]
    listed = [line[2:].split()[0] for line in box.splitlines() if line.startswith("│ ") and line[2] != " "]
    assert listed[:6] == ["inspect", "fit", "diagnose", "compare", "report", "simulate"]
    assert "batch" in listed[6:] and "trend" in listed[6:]
    for args in (["--help"], ["fit", "--help"], ["diagnose", "--help"]):
        code, out, _ = run(args, capsys)
        assert code == 0 and "--help" in out
        assert "<bool>" not in out
