"""The derived-inputs recovery test (issue 16, item 5) and the input uncertainty (item 3).

Three synthetic laps are fitted once with the true wheel inputs and once with inputs derived from speed and the
two accelerations only (the IMU noise of tyrefit.synth.generator.ImuSpec, filtered at 5 Hz):

* with the generating car the derivation meets the acceptance on every corner (p1, p3 within 5 %, p2 within
  0.003, RMSE within 20 % of the true-input fit);
* with a car description off by +2 % mass, +10 % CoG height and +10 % aero it does not (measured: p1 up to
  +8.7 %, p3 up to -15 %, RMSE +28 % to +93 %; docs/car.md): temperatures cannot tell that car from the
  true one, so what is asked instead is that the input uncertainty reported for it covers the error it makes
  (here over the car's own parameters; the tyre's: tests/vehicle/test_derive_honesty.py).
"""

from __future__ import annotations

import warnings

import pytest
import yaml

from tyrefit import params
from tyrefit.derived_fit import PERTURBATIONS, compare_fits, fit_derived, input_uncertainty, motion_only
from tyrefit.fitting import fit
from tyrefit.io import load
from tyrefit.io.schema import CORNERS, MODEL_INPUTS
from tyrefit.synth.generator import generate
from tyrefit.vehicle import Car
from tyrefit.vehicle.carfile import perturbed

OFF_CAR = perturbed(Car(), mass=1.02, cog_height=1.10, aero=1.10)
CAR_KEYS = ("mass", "cog_height", "aero", "roll_balance")


@pytest.fixture(scope="module")
def stint(tmp_path_factory):
    path = tmp_path_factory.mktemp("recovery") / "stint.mcap"
    generate(3, seed=11).write(path, truth_file=False)
    tel = load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        true = fit(tel)
    return tel, motion_only(tel), true


@pytest.fixture(scope="module")
def off_fit(stint):
    _, bare, _ = stint
    return fit_derived(bare, OFF_CAR)


def test_motion_only_keeps_speed_and_the_accelerations(stint):
    _, bare, _ = stint
    assert {"speed", "accel_x", "accel_y"} <= set(bare.data.columns)
    assert not {f"{b}_{c}" for b in MODEL_INPUTS for c in CORNERS} & set(bare.data.columns)
    assert not {"yaw_rate", "steering", "wheel_speed_FL", "damper_FL"} & set(bare.data.columns)


def test_exact_car_meets_the_acceptance(stint):
    _, bare, true = stint
    cmp = compare_fits(true, fit_derived(bare, Car()))
    assert cmp.accepted and set(cmp.corners) == set(true.corners)
    for c, e in cmp.corners.items():
        assert abs(e["p1"]["rel"]) <= 0.05 and abs(e["p3"]["rel"]) <= 0.05, (c, e)
        assert abs(e["p2"]["abs"]) <= 0.003, (c, e)
        assert e["rmse_rel"] <= 0.20, (c, e)
        assert e["accepted"]


def test_car_off_still_keeps_p2_within_its_tolerance(stint, off_fit):
    _, _, true = stint
    for c, e in compare_fits(true, off_fit).corners.items():
        assert abs(e["p2"]["abs"]) <= 0.003, (c, e)


def test_input_uncertainty_covers_the_error_of_the_car_description(stint, off_fit):
    """The true car lies inside the perturbed ranges (mass / 1.02, h / 1.1, aero / 1.1): to first order the
    error it makes is within the worst case of the half-ranges, and far above the statistical stderr."""
    _, bare, true = stint
    rep = input_uncertainty(bare, OFF_CAR, perturbations={k: PERTURBATIONS[k] for k in CAR_KEYS}, laws=False).to_dict()
    assert set(rep["perturbations"]) == set(CAR_KEYS) and rep["refits"] == 9
    assert len(rep["derived_channels"]) == 24
    for c, block in rep["corners"].items():
        for n in ("p1", "p3"):
            e = block["parameters"][n]
            assert e["value"] == pytest.approx(off_fit[c].params[n].value, rel=1e-9)
            err = abs(e["value"] - true[c].params[n].value)
            assert err <= e["input_worst"], (c, n, err, e)
            assert e["input_spread"] > 10 * e["stderr"], (c, n, e)
            lo, hi = e["by_input"]["mass"]
            assert lo != hi


def test_parameter_file_says_which_inputs_were_estimated(tmp_path, off_fit):
    path = params.write(off_fit, tmp_path / "p.yaml", command="test")
    data = yaml.safe_load(path.read_text())
    derived = data["provenance"]["inputs"][0]["derived"]
    assert set(derived) == {f"{b}_{c}" for b in MODEL_INPUTS for c in CORNERS}
    assert derived["fz_FL"].startswith("car model: static load, downforce, longitudinal and lateral load transfer")
    assert params.load(path).provenance["inputs"][0]["derived"] == derived
