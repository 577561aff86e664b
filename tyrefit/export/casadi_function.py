"""The serialised ``casadi.Function`` of the fitted model, readable from CasADi in Python, MATLAB and C++.

``--casadi FILE`` writes ``FILE``, the function ``tyre(x, u, p, c) -> (xdot, y, Q)`` (the built
model's right-hand side, sensor reading and heat flows: the same expressions the fit used),
and ``FILE.json`` with the names, units and each corner's fitted parameters, constants and
initial state::

    f = casadi.Function.load("tyre.casadi")            # Python; MATLAB: Function.load(...)
    xdot, y, Q = f(x, u, p, c)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import casadi as ca

from ..io.schema import CHANNELS
from ..outputs import atomic_write_bytes, atomic_write_text, json_text
from .variables import ExportModel

__all__ = ["function", "sidecar", "sidecar_path", "write_casadi"]


def function(model: ExportModel) -> ca.Function:
    """``tyre(x, u, p, c) -> (xdot, y, Q)`` from the built model's own functions."""
    b = model.built
    x, u, p, c = b.rhs.sx_in()
    return ca.Function("tyre", [x, u, p, c], [b.rhs(x, u, p, c), b.output(x, u, p, c), b.flows(x, u, p, c)],
                       ["x", "u", "p", "c"], ["xdot", "y", "Q"])


def sidecar_path(path: str | Path) -> Path:
    return Path(str(path) + ".json")


def sidecar(model: ExportModel) -> dict:
    """What the function's vectors hold, and each corner's values."""
    b = model.built
    units = {n: CHANNELS[n].unit if n in CHANNELS else "s" for n in b.input_names}
    return {
        "function": "tyre(x, u, p, c) -> (xdot, y, Q)",
        "x": {"names": b.state_names, "unit": "degC"},
        "u": {"names": b.input_names, "units": [units[n] for n in b.input_names]},
        "p": {"names": b.param_names, "units": [model.params[model.corners[0]][n].unit for n in b.param_names]},
        "c": {"names": list(b.constant_names)},
        "xdot": {"unit": "K/s"}, "y": {"unit": "degC", "what": "the tread sensor reading"},
        "Q": {"names": b.term_names, "unit": "W"},
        "corners": {c: {"p": model.parameter_vector(c).tolist(), "c": model.constants(c).tolist(),
                        "x0": model.initial_state(c).tolist()} for c in model.corners},
        "provenance": model.provenance,
    }


def write_casadi(model: ExportModel, path: str | Path) -> Path:
    """Write the serialised function to ``path`` and its description to ``path.json`` (atomically)."""
    with tempfile.TemporaryDirectory(prefix="tyrefit-casadi-") as tmp:
        saved = Path(tmp, "tyre.casadi")
        function(model).save(str(saved))  # Function.load reads this format (not serialize()'s text)
        atomic_write_bytes(path, saved.read_bytes())
    atomic_write_text(sidecar_path(path), json_text(sidecar(model)))
    return Path(path)
