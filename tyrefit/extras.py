"""Optional extras: import a dependency that only some commands need, or say which extra to install.

``pip install tyrefit`` installs what loading, fitting, diagnosing, reporting and the race need.
The rest comes with an extra (see ``[project.optional-dependencies]`` in pyproject.toml)::

    mod = require("export", "fmpy")      # the module, or MissingExtraError naming tyrefit[export]

A missing extra is a :class:`~tyrefit.exceptions.MissingExtraError`: the CLI prints it in one line
and exits with code 2.  Nothing is imported silently in its place.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .exceptions import MissingExtraError

__all__ = ["EXTRAS", "PACKAGES", "require"]

#: extra -> what it is for (the message's words)
EXTRAS = {
    "games": "game telemetry (the F1 and iRacing readers)",
    "batch": "batch fits and strategy searches on Dask",
    "export": "exporting the fitted model (FMU validation with FMPy)",
    "live": "the live estimator's Foxglove server",
}


#: import name -> the name pip installs it by, where they differ
PACKAGES = {"f1": "f1-packets", "irsdk": "pyirsdk", "distributed": "distributed", "foxglove": "foxglove-sdk"}


def require(extra: str, module: str, *, what: str | None = None) -> ModuleType:
    """Import ``module``, or raise :class:`MissingExtraError` naming ``pip install 'tyrefit[extra]'``."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}")
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        missing = getattr(exc, "name", None) or top
        also = "" if missing.split(".")[0] == top else f" (it needs {missing!r})"
        raise MissingExtraError(
            f"{what or EXTRAS[extra]} needs the optional package {PACKAGES.get(top, top)!r}, which is not "
            f"installed{also}; "
            f"install it with: pip install 'tyrefit[{extra}]'") from None
