"""The FMUs, replayed in FMPy along lap 1 of the bundled stint, against tyrefit.simulate."""

from __future__ import annotations

import hashlib
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from tyrefit import __version__
from tyrefit import params as P
from tyrefit.export import fitted_model
from tyrefit.export.replay import input_table, run_fmu

from .conftest import reference

CORNERS = ("FL", "FR", "RL", "RR")
#: the FMUs' tolerance against tyrefit.simulate [degC] (the issue's acceptance)
FMU_TOL_C = 0.02


def _outputs(model, names=("tread", "carcass", "sensor")):
    return [f"{c}.{n}" for c in model.corners for n in names]


def _replay_error(stint, params_file, fmu, rows, trust_terms=False, **kw):
    """Largest |FMU - simulate| per output kind over every corner, and the FMU's heat flows' error [W]."""
    model = fitted_model(params_file, trust_terms=trust_terms)
    flows = [f"Q.{t}" for t in model.built.term_names]
    got = run_fmu(fmu, input_table(model, stint, rows), _outputs(model, ("tread", "carcass", "sensor", *flows)),
                  **kw)
    err: dict[str, float] = {}
    for c in model.corners:
        ref = reference(stint, params_file, c, rows, trust_terms)
        for key, want in ref.items():
            kind = "Q" if key.startswith("Q.") else key
            err[kind] = max(err.get(kind, 0.0), float(np.abs(got[f"{c}.{key}"] - want).max()))
    return err


def test_the_recording_is_gap_free(stint):
    assert stint.meta.segments in (None, [(0, stint.time.size)])
    assert np.ptp(np.diff(stint.time)) < 1e-9


def test_fmi3_model_exchange_matches_simulate_on_every_corner(stint, lap1, fitted, exports):
    """FMPy's CVode at rtol 1e-8, inputs linear between the rows, one full lap of all four corners."""
    assert validate_fmu(str(exports["fmi3"])) == []
    err = _replay_error(stint, fitted["base"], exports["fmi3"], lap1)
    assert err["tread"] < FMU_TOL_C and err["carcass"] < FMU_TOL_C and err["sensor"] < FMU_TOL_C, err
    assert err["Q"] < 1.0, err   # W, against flows of several kW


def test_fmi3_model_description_is_the_fitted_model(fitted, exports):
    path = fitted["base"]
    pf = P.load(path)
    md = read_model_description(str(exports["fmi3"]))
    by_name = {v.name: v for v in md.modelVariables}
    assert not [n for n in by_name if "__assign__" in n]
    assert md.variableNamingConvention == "structured"
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    assert sha in md.description and __version__ in md.description and pf.model().signature() in md.description
    xml = zipfile.ZipFile(exports["fmi3"]).read("modelDescription.xml").decode()
    assert f'parameter_file_sha256="{sha}"' in xml and 'type="org.tyrefit.provenance"' in xml
    for c in CORNERS:
        for name, p in pf.parameters(c).items():
            v = by_name[f"{c}.{name}"]
            assert (v.causality, v.variability) == ("parameter", "tunable")
            assert float(v.start) == p.value and float(v.min) == p.bounds[0] and float(v.max) == p.bounds[1]
        assert float(by_name[f"{c}.tread0"].start) == pf.initial_state(c)["tread_temp_C"]
        assert float(by_name[f"{c}.carcass0"].start) == pf.initial_state(c)["carcass_temp_C"]
        assert by_name[f"{c}.fx"].unit == "N" and by_name[f"{c}.slip_angle"].unit == "rad"
        assert by_name[f"{c}.wheel_vx"].causality == "input" and by_name[f"{c}.Q.friction"].unit == "W"
        assert by_name[f"{c}.sensor"].causality == "output" and by_name[f"{c}.tread"].unit == "degC"
    assert by_name["speed"].unit == "m/s" and by_name["track_temp"].causality == "input"
    assert md.numberOfContinuousStates == 8
    units = {u.name: u for u in md.unitDefinitions}
    assert units["degC"].baseUnit.K == 1 and units["degC"].baseUnit.offset == 273.15
    assert units["N"].baseUnit.kg == 1 and units["N"].baseUnit.s == -2


def test_fmi3_parameters_and_initial_temperatures_are_live(stint, short, fitted, exports):
    """Setting a start value changes the run as it changes tyrefit's: tread0 + 5 K and p1 halved."""
    model = fitted_model(fitted["base"], ["FL"])
    rows = short[:300]
    pf = P.load(fitted["base"])
    init = pf.initial_state("FL")
    params = pf.parameters("FL")
    p1 = params["p1"].value / 2
    params.set("p1", value=p1)
    import tyrefit

    sim = tyrefit.simulate(stint, "FL", params, model=pf.model(), tread0=init["tread_temp_C"] + 5.0,
                           carcass0=init["carcass_temp_C"])
    got = run_fmu(exports["fmi3"], input_table(fitted_model(fitted["base"]), stint, rows), ["FL.tread"],
                  start_values={"FL.tread0": init["tread_temp_C"] + 5.0, "FL.p1": p1})
    assert got["FL.tread"][0] == pytest.approx(init["tread_temp_C"] + 5.0, abs=1e-12)
    assert np.abs(got["FL.tread"] - sim.tread[rows]).max() < FMU_TOL_C
    assert np.abs(sim.tread[rows][-1] - reference(stint, fitted["base"], "FL", rows)["tread"][-1]) > 1.0
    assert model.corners == ("FL",)


def test_fmi2_co_simulation_matches_simulate_at_the_recording_step(stint, lap1, fitted, exports):
    """One communication step per row with the inputs' slopes: tyrefit's own RK4 step, to rounding."""
    assert validate_fmu(str(exports["fmi2"])) == []
    md = read_model_description(str(exports["fmi2"]))
    assert md.fmiVersion == "2.0" and md.coSimulation.canInterpolateInputs
    assert md.defaultExperiment.stepSize == "0.01"
    err = _replay_error(stint, fitted["base"], exports["fmi2"], lap1)
    assert max(err["tread"], err["carcass"], err["sensor"]) < 1e-9, err
    held = _replay_error(stint, fitted["base"], exports["fmi2"], lap1[:1000], input_derivatives=False)
    assert 1e-3 < held["tread"] < 1.0, held   # zero-order hold: inputs a step late, measurably off


@pytest.mark.parametrize("kind", ["user", "discovered"])
def test_fmi3_with_a_user_or_discovered_term(stint, short, fitted, exports, kind):
    fmu = exports[f"{kind}3"]
    assert validate_fmu(str(fmu)) == []
    model = fitted_model(fitted[kind], trust_terms=True)
    term = "brake_duct_heat" if kind == "user" else "discovered_FL"
    by_name = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    assert f"FL.Q.{term}" in by_name and model.built.term_names[-1] == term
    extra = [p for p in model.built.param_names if p not in ("p1", "p2", "p3")]
    assert extra and all(by_name[f"RR.{p}"].variability == "tunable" for p in extra)
    if kind == "discovered":
        assert by_name["distance"].causality == "input" and by_name["distance"].unit == "m"
    err = _replay_error(stint, fitted[kind], fmu, short, trust_terms=True)
    assert max(err["tread"], err["carcass"], err["sensor"]) < FMU_TOL_C, err


def test_a_term_that_reads_time_gets_the_exports_time(tmp_path, stint, short, fitted):
    """ambient_drift heats with the time since the start: both FMUs take it from their own clock, the C
    example from the CSV's time column."""
    import subprocess

    from tyrefit.codegen import find_compiler
    from tyrefit.export import export
    from tyrefit.model.inputs import model_inputs

    model = fitted_model(fitted["drift"], ["FL"])
    assert "time" in model.built.input_names and "time" not in [v.name for v in model.inputs]
    assert P.load(fitted["drift"]).parameters("FL")["drift_rate"].value != 0.0
    export(fitted["drift"], fmu=tmp_path / "d3.fmu", corners=["FL"])
    export(fitted["drift"], fmu=tmp_path / "d2.fmu", fmi=2, corners=["FL"], c_dir=tmp_path / "c")
    ref = reference(stint, fitted["drift"], "FL", short)
    table = input_table(model, stint, short)
    for fmu, tol in (("d3.fmu", FMU_TOL_C), ("d2.fmu", 1e-9)):
        assert validate_fmu(str(tmp_path / fmu)) == []
        got = run_fmu(tmp_path / fmu, table, ["FL.tread", "FL.Q.ambient_drift"])
        assert np.abs(got["FL.tread"] - ref["tread"]).max() < tol, fmu
        assert np.abs(got["FL.Q.ambient_drift"] - ref["Q.ambient_drift"]).max() < 1.0, fmu
    c = tmp_path / "c"
    assert "#define TYRE_TIME_INDEX 9" in (c / "tyre.h").read_text()
    subprocess.run([find_compiler(), "-O2", "-o", "tyre", "main.c", "tyre.c", "tyre_model.c", "-lm"], cwd=c,
                   check=True)
    U = np.delete(model_inputs(model.built, stint, "FL")[short], model.built.input_names.index("time"), axis=1)
    np.savetxt(tmp_path / "lap.csv", np.column_stack([stint.time[short], U]), delimiter=",", fmt="%.17g",
               header="time,...", comments="")
    run = subprocess.run([str(c / "tyre"), "FL", str(tmp_path / "lap.csv")], capture_output=True, text=True,
                         check=True)
    assert np.abs(np.loadtxt(run.stdout.splitlines(), delimiter=",")[:, 1] - ref["tread"]).max() < 1e-6


def test_fmi2_initial_temperatures_are_set_before_initialization_only(stint, fitted, exports):
    from fmpy import extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    pf = P.load(fitted["base"])
    tread0 = pf.initial_state("RL")["tread_temp_C"] + 5.0
    md = read_model_description(str(exports["fmi2"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(exports["fmi2"])),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fixed")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.setReal([vr["RL.tread0"]], [tread0])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        assert fmu.getReal([vr["RL.tread"], vr["RL.state.tread"]]) == [tread0, tread0]
        fmu.setReal([vr["RL.p1"]], [0.5])                      # tunable: accepted during the run
        with pytest.raises(FMICallException, match=r"fmi2SetReal failed with status 3 \(error\)"):
            fmu.setReal([vr["RL.tread0"]], [tread0 + 1.0])     # fixed: refused after initialization
    finally:
        fmu.freeInstance()
