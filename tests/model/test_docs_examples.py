"""The example term in tyrefit.model.terms' documentation builds and heats as it says."""

import textwrap

import numpy as np

import tyrefit.model.terms as terms_module
from tyrefit.model import Parameter, Term, ThermalModel


def _example_source() -> str:
    doc = terms_module.__doc__
    start = doc.index("    class KerbHeat(Term):")
    end = doc.index("Departures from the printed equations")
    return textwrap.dedent(doc[start:end])


def test_the_documented_term_builds_and_gives_its_heat():
    ns = {"Term": Term, "Parameter": Parameter}
    exec(compile(_example_source(), "terms-doc-example", "exec"), ns)  # code from our own docstring
    built = ThermalModel().add(ns["KerbHeat"]()).build()
    assert "k_kerb" in built.param_names
    p = built.default_parameters("FL")
    p.set("k_kerb", value=0.5)
    u = np.array([{"fz": 8000.0, "ambient_temp": 25.0, "track_temp": 35.0}.get(n, 10.0) for n in built.input_names])
    q = np.asarray(built.flows(built.initial_state(80.0, 80.0), u, built.param_vector(p),
                               built.constants("FL"))).ravel()
    # 0.5 W/N over 2 kN above the threshold: 1000 W
    assert abs(q[built.term_names.index("kerb_heat")] - 1000.0) < 1e-3
