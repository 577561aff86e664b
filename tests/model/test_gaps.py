"""One simulator and one gap policy: what happens across a gap, and every consumer sees the same."""

import warnings

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.diagnostics.candidates import library, sensitivities
from tyrefit.diagnostics.diagnose import diagnose
from tyrefit.exceptions import FitSetupError, ParamsFileError
from tyrefit.fitting import FitOptions, fit
from tyrefit.io import write_mcap
from tyrefit.model.simulate import simulate
from tyrefit.model.simulator import GapPolicy, Simulator
from tyrefit.params import load as load_params, write as write_params
from tyrefit.synth.generator import generate, quantized

INPUT_PREFIXES = ("fx_", "fy_", "fz_", "slip_", "wheel_vx_")


def _input_columns(frame):
    return [c for c in frame.columns if c.startswith(INPUT_PREFIXES)] + ["speed"]


def _with_holes(frame, holes, also=()):
    out = frame.copy()
    cols = _input_columns(frame) + list(also)
    for a, b in holes:
        out.loc[(out["time"] > a) & (out["time"] < b), cols] = np.nan
    return out


def _load(frame, path):
    write_mcap(frame, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the gap warnings are tested in tests/io
        return tio.load(path)


@pytest.fixture(scope="module")
def stint():
    return generate(2, seed=11)


def test_each_gap_is_judged_against_the_tread_time_constant(stint, tmp_path):
    frame = quantized(stint.frame)
    holes = [(30.0, 30.6), (60.0, 60.9), (90.0, 130.0)]
    tel = _load(_with_holes(frame, holes), tmp_path / "holes.mcap")
    trace = Simulator().trace(tel, "FL")
    assert 1.0 < trace.tread_tau_s < 10.0
    assert [g.action for g in trace.gaps] == ["integrated, tread re-anchored"] * 2 + ["carried, tread re-anchored"]
    step = 1.0 / tel.meta.grid_rate_hz
    # the duration of a gap is the time between the rows either side of it
    assert [g.duration for g in trace.gaps] == pytest.approx([0.6, 0.9, 40.0], abs=1e-6)
    # an integrated gap adds the steps inside it to the simulation grid, a carried one does not
    added = trace.sim_time.size - trace.time.size
    assert added == sum(round(g.duration / step) - 1 for g in trace.gaps[:2]) == 59 + 89
    summary = trace.gap_summary()
    assert summary["gaps"]["integrated, tread re-anchored"]["count"] == 2
    bridge_all = Simulator(gaps=GapPolicy(integrate_up_to_tau=100.0, tread_after_gap="bridge")).trace(tel, "FL")
    assert [g.action for g in bridge_all.gaps] == ["integrated"] * 3


def test_an_integrated_gap_lasts_its_real_duration(stint, tmp_path):
    """With constant inputs a bridge is exact: across a gap the states match the gapless recording."""
    frame = quantized(stint.frame)
    for col in _input_columns(frame):
        frame[col] = float(np.median(frame[col]))
    full = _load(frame, tmp_path / "full.mcap")
    gapped = _load(_with_holes(frame, [(40.0, 40.8)]), tmp_path / "gap.mcap")
    rows = np.searchsorted(full.time, gapped.time)
    after = gapped.meta.segments[1][0]
    x0 = (70.0, 65.0)
    ref = simulate(full, "FL", tread0=x0[0], carcass0=x0[1])
    bridged = simulate(gapped, "FL", tread0=x0[0], carcass0=x0[1], gaps=GapPolicy(tread_after_gap="bridge"))
    np.testing.assert_allclose(bridged.states, ref.states[rows], atol=1e-9)
    # re-anchored: the tread starts again from the readings after the gap, the carcass is the integrated one
    anchored = simulate(gapped, "FL", tread0=x0[0], carcass0=x0[1])
    np.testing.assert_allclose(anchored.carcass[after], ref.carcass[rows[after]], atol=1e-9)
    reads = gapped.mask("tread_temp", "FL")
    first = np.flatnonzero(reads[after:])[0] + after
    assert abs(anchored.tread[after] - gapped.channel("tread_temp", "FL")[first]) < 1.0
    # dropping the gap's time (the old policy: states carried, no time passes) leaves the carcass behind
    carried = simulate(gapped, "FL", tread0=x0[0], carcass0=x0[1], gaps=GapPolicy(integrate_up_to_tau=0.0))
    rate = (ref.carcass[rows[after]] - ref.carcass[rows[after - 1]])
    assert abs(carried.carcass[after] - ref.carcass[rows[after]]) > 0.5 * abs(rate)


@pytest.fixture(scope="module")
def gapped(stint, tmp_path_factory):
    """Two laps with 40 gaps of 0.2-0.9 s in the inputs and the readings, as game and logger data have."""
    frame = quantized(stint.frame)
    rng = np.random.default_rng(3)
    t_end = float(frame["time"].iloc[-1])
    holes = [(a, a + rng.uniform(0.2, 0.9)) for a in np.sort(rng.uniform(5.0, t_end - 5.0, 40))]
    temps = [c for c in frame.columns if c.startswith("tread_temp")]
    return _load(_with_holes(frame, holes, also=temps), tmp_path_factory.mktemp("gaps") / "gapped.mcap")


def test_the_fit_recovers_the_parameters_across_many_short_gaps(stint, gapped):
    assert len(gapped.meta.segments) > 25
    res = fit(gapped)
    for c in ("FL", "FR", "RL", "RR"):
        truth = stint.truth["parameters"][c]
        assert res[c].value("p1") == pytest.approx(truth["p1"], rel=0.01), c
        assert res[c].value("p3") == pytest.approx(truth["p3"], rel=0.05), c
        assert res[c].rmse < 0.6, c
    # keeping the bridged tread across gaps that hide the inputs leaves transients after each gap
    bridged = fit(gapped, corners=["FL"], gaps=GapPolicy(tread_after_gap="bridge"))["FL"]
    assert bridged.rmse > 2 * res["FL"].rmse


def test_fit_diagnosis_score_test_and_simulation_see_the_same_residual(gapped, tmp_path):
    res = fit(gapped, corners=["FL"])
    cf = res["FL"]
    expected = cf.residuals["residual"].to_numpy()
    diag = diagnose(gapped, res, corners=["FL"], stability=False, refit_top=0)
    np.testing.assert_array_equal(diag["FL"].baseline.residuals["residual"].to_numpy(), expected)
    # through the parameter file as well
    path = write_params(res, tmp_path / "p.yaml")
    diag_file = diagnose(gapped, load_params(path), corners=["FL"], stability=False, refit_top=0)
    np.testing.assert_allclose(diag_file["FL"].baseline.residuals["residual"].to_numpy(), expected, atol=1e-9)
    init = cf.initial_states[0]
    values = {n: e.value for n, e in cf.params.items()}
    free = [n for n, e in cf.params.items() if e.vary]
    # the score tests run on the fit's trajectory: every library candidate at its neutral value leaves it
    # unchanged, but for the sensor lag, whose neutral time constant is 0.1 ms, not 0
    exact = [e for e in library(gapped) if e.name != "sensor_lag"]
    sens = sensitivities(gapped, "FL", values, free, init["carcass_temp_C"], init["tread_temp_C"], exact)
    np.testing.assert_allclose(sens.resid, expected, atol=1e-9)
    lagged = sensitivities(gapped, "FL", values, free, init["carcass_temp_C"], init["tread_temp_C"], library(gapped))
    np.testing.assert_allclose(lagged.resid, expected, atol=0.02)
    sim = simulate(gapped, "FL", cf.parameters(), tread0=init["tread_temp_C"], carcass0=init["carcass_temp_C"])
    rows = np.flatnonzero(gapped.mask("tread_temp", "FL"))
    np.testing.assert_allclose(sim.output[rows] - gapped.channel("tread_temp", "FL")[rows], expected, atol=1e-9)


def test_the_gap_policy_is_recorded_and_checked(gapped, tmp_path):
    policy = GapPolicy(integrate_up_to_tau=3.0, tread_after_gap="bridge")
    res = fit(gapped, corners=["RR"], options=FitOptions(gaps=policy, fix={"p1": 1.0, "p2": 0.02, "p3": 180.0}))
    pf = load_params(write_params(res, tmp_path / "p.yaml"))
    assert pf.gaps == policy
    assert pf.provenance["fit_options"]["gaps"] == {"integrate_up_to_tau": 3.0, "tread_after_gap": "bridge"}
    text = (tmp_path / "p.yaml").read_text().replace("tread_after_gap: bridge", "tread_after_gap: jump")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(ParamsFileError, match=r"provenance.fit_options.gaps: gap policy: tread_after_gap "
                                              r"'jump' is unknown; use one of reanchor, bridge"):
        load_params(tmp_path / "bad.yaml")


@pytest.mark.parametrize("kw, message", [
    ({"integrate_up_to_tau": -1}, "gap policy: integrate_up_to_tau -1: give a number >= 0"),
    ({"integrate_up_to_tau": float("nan")}, "gap policy: integrate_up_to_tau nan: give a number >= 0"),
    ({"tread_after_gap": "restart"}, "gap policy: tread_after_gap 'restart' is unknown; use one of reanchor, bridge"),
])
def test_a_bad_gap_policy_is_refused(kw, message):
    with pytest.raises(FitSetupError, match=message.replace("(", r"\(")):
        GapPolicy(**kw)


def test_the_cli_takes_the_gap_policy_and_says_what_it_did(gapped, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(sys.executable).with_name("tyrefit")
    src = gapped.meta.source
    proc = subprocess.run([str(script), "fit", src, "--corners", "FL", "--fix", "p2=0.02", "--fix", "p3=180",
                           "-o", str(tmp_path / "p.yaml")], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    n = sum(1 for _ in gapped.meta.segments) - 1
    assert "gaps (tread time constant" in proc.stdout and f"{n} integrated, tread re-anchored" in proc.stdout
    bad = subprocess.run([str(script), "fit", src, "--tread-after-gap", "jump", "-o", str(tmp_path / "q.yaml")],
                         capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2
    assert "gap policy: tread_after_gap 'jump' is unknown; use one of reanchor, bridge" in bad.stderr + bad.stdout
    assert "Traceback" not in bad.stderr and not (tmp_path / "q.yaml").exists()
