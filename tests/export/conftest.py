"""Fitted parameter files and their exports, made once per test session.

The recording is the bundled ``telemetry/stint_5laps.mcap`` (gap-free: one segment, a 0.01 s
step); the models are fitted on lap 1 and the exports replayed along its rows.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import tyrefit
from tyrefit import params as P
from tyrefit.model import ThermalModel
from tyrefit.model.effects import resolve

REPO = Path(__file__).resolve().parents[2]
STINT = REPO / "telemetry" / "stint_5laps.mcap"
USER_TERMS = REPO / "tests" / "diagnostics" / "user_terms.py"
#: the rows replayed: lap 1 (and, for the slower FMI 3 runs of the extended models, its first 30 s)
SHORT_S = 30.0


@pytest.fixture(scope="session")
def stint():
    return tyrefit.load(STINT)


@pytest.fixture(scope="session")
def lap1(stint) -> np.ndarray:
    rows = np.flatnonzero(stint.data["lap"].to_numpy() == 1)
    assert rows[0] == 0 and np.all(np.diff(rows) == 1)
    return rows


@pytest.fixture(scope="session")
def short(stint, lap1) -> np.ndarray:
    return lap1[stint.time[lap1] - stint.time[0] <= SHORT_S]


def _fit(tel, model, path: Path) -> Path:
    P.write(tyrefit.fit(tel, laps=[1], model=model), path)
    return path


@pytest.fixture(scope="session")
def fitted(tmp_path_factory, stint):
    """name -> parameter file: the paper's model, one with a user term, one with a discovered term."""
    from tyrefit.diagnostics.discovered_source import CLASS_NAME, term_source
    from tyrefit.diagnostics.features import feature_library
    from tyrefit.model.data import DataContext

    root = tmp_path_factory.mktemp("fitted")
    from tyrefit.model import effects as fx

    files = {"base": _fit(stint, ThermalModel(), root / "base.yaml"),
             "drift": _fit(stint, ThermalModel().add(fx.get("ambient_drift").configure(DataContext.of(stint))),
                           root / "drift.yaml")}
    user = root / "user"
    user.mkdir()
    shutil.copy(USER_TERMS, user / "user_terms.py")
    files["user"] = _fit(stint, ThermalModel().add(resolve(f"{user / 'user_terms.py'}:BrakeDuctHeat")),
                         user / "params.yaml")
    found = root / "found"
    found.mkdir()
    lib = {f.name: f for f in feature_library(DataContext.of(stint).lap_length)}
    feats = [lib["patch3w2"], lib["alpha_ramp1_sq_load"]]
    values = {"k_patch3w2": 200.0, "k_alpha_ramp1_sq_load": 1.0,
              **{sp.name: sp.value for f in feats for sp in f.shape}}
    bounds = {"k_patch3w2": (-5e3, 5e3), "k_alpha_ramp1_sq_load": (-1e3, 1e3)}
    (found / "discovered.py").write_text(term_source("FL", feats, values, bounds, "a discovered term (test)"))
    files["discovered"] = _fit(stint, ThermalModel().add(resolve(f"{found / 'discovered.py'}:{CLASS_NAME}")),
                               found / "params.yaml")
    return files


@pytest.fixture(scope="session")
def exports(tmp_path_factory, fitted):
    """Every export, written once: name -> path."""
    from tyrefit.export import export

    out = tmp_path_factory.mktemp("exports")
    paths = {"fmi3": out / "base3.fmu", "fmi2": out / "base2.fmu", "c": out / "c", "casadi": out / "base.casadi",
             "user3": out / "user3.fmu", "discovered3": out / "discovered3.fmu"}
    export(fitted["base"], fmu=paths["fmi3"], c_dir=paths["c"], casadi_file=paths["casadi"])
    export(fitted["base"], fmu=paths["fmi2"], fmi=2)
    export(fitted["user"], fmu=paths["user3"], trust_terms=True)
    export(fitted["discovered"], fmu=paths["discovered3"], trust_terms=True)
    return paths


def reference(stint, params_file: Path, corner: str, rows: np.ndarray, trust_terms: bool = False):
    """``tyrefit.simulate`` of the file's model from its initial state, at ``rows``: states, reading, flows."""
    pf = P.load(params_file, trust_terms=trust_terms)
    init = pf.initial_state(corner)
    sim = tyrefit.simulate(stint, corner, pf.parameters(corner), model=pf.model(),
                           tread0=init["tread_temp_C"], carcass0=init["carcass_temp_C"])
    flows = sim.heat_flows()
    return {"tread": sim.tread[rows], "carcass": sim.carcass[rows], "sensor": sim.output[rows],
            **{f"Q.{t}": flows[t].to_numpy()[rows] for t in sim.model.term_names}}
