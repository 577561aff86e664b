"""Race-optimiser fixtures: one parameter file fitted on generated telemetry, shared by the session.

The tests use coarse grids and few laps; the compiled problems are built with
``-O0`` (4x faster to compile, slightly slower to run) and cached under
``$TYREFIT_CACHE`` like the thermal model's kernels.
"""

from __future__ import annotations

import pytest

from tyrefit.race import IpoptSettings

#: solver settings for the tests
FAST = IpoptSettings(opt_level="-O0")


@pytest.fixture(scope="session")
def fitted_params(tmp_path_factory):
    """A parameter YAML fitted on a generated 2-lap stint (the same path a user takes)."""
    from tyrefit import params
    from tyrefit.fitting import fit
    from tyrefit.io import load
    from tyrefit.synth.generator import generate

    root = tmp_path_factory.mktemp("race")
    syn = generate(2, seed=0)
    syn.write(root / "stint.mcap")
    path = root / "fitted.yaml"
    params.write(fit(load(root / "stint.mcap")), path)
    return path


@pytest.fixture(scope="session")
def pf(fitted_params):
    from tyrefit import params

    return params.load(fitted_params)
