"""The combined-slip laws of the tyre, the car file's `tyre.combined_slip`, the perturbation ranges and the car
record of a parameter file."""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest
import yaml

from tyrefit.exceptions import CarFileError
from tyrefit.vehicle import Car, Tyre, load_car, sample_car_path
from tyrefit.vehicle.carfile import car_from_dict
from tyrefit.vehicle.errors import VehicleError
from tyrefit.vehicle.record import annotate_parameters, car_differences, car_record, params_car_block, recorded_car
from tyrefit.vehicle.tyre import COMBINED_SLIP_LAWS
from tyrefit.vehicle.uncertainty import PERTURBATIONS, SOURCES, other_laws, perturbed_car, with_law

FZ = 4000.0


def _pure_share(t: Tyre, s: float) -> float:
    """sin(C atan(B s - E (B s - atan(B s)))) by hand, s the normalised slip."""
    b, e, c = t.stiffness_b, t.curvature_e, t.shape
    return math.sin(c * math.atan(b * s - e * (b * s - math.atan(b * s))))


@pytest.mark.parametrize("law", COMBINED_SLIP_LAWS)
def test_every_law_is_the_same_curve_in_pure_slip(law):
    t = Tyre(combined_slip=law)
    d = t.peak_force(FZ)
    fx, fy = t.forces(0.0, 0.5 * t.peak_slip_ratio, FZ)
    assert fx == pytest.approx(d * _pure_share(t, 0.5), rel=1e-12) and fy == 0.0
    alpha = math.atan(0.7 * math.tan(t.peak_slip_angle))
    fx, fy = t.forces(alpha, 0.0, FZ)
    assert fy == pytest.approx(d * _pure_share(t, 0.7), rel=1e-12) and fx == 0.0


def test_combined_slip_by_hand_for_independent_and_ellipse():
    """At half the peak slip ratio and 0.7 of the peak slip angle: independent keeps the pure lateral force,
    the ellipse scales it by sqrt(1 - (Fx / mu Fz)^2), similarity uses the combined slip hypot(0.5, 0.7)."""
    base = Tyre()
    alpha = math.atan(0.7 * math.tan(base.peak_slip_angle))
    kappa = 0.5 * base.peak_slip_ratio
    d = base.peak_force(FZ)
    nx, ny = _pure_share(base, 0.5), _pure_share(base, 0.7)
    ind = Tyre(combined_slip="independent").forces(alpha, kappa, FZ)
    ell = Tyre(combined_slip="ellipse").forces(alpha, kappa, FZ)
    sim = base.forces(alpha, kappa, FZ)
    assert ind == pytest.approx((d * nx, d * ny), rel=1e-12)
    assert ell == pytest.approx((d * nx, d * ny * math.sqrt(1 - nx * nx)), rel=1e-12)
    sigma = math.hypot(0.5, 0.7)
    share = _pure_share(base, sigma)
    assert sim == pytest.approx((d * share * 0.5 / sigma, d * share * 0.7 / sigma), rel=1e-12)


@pytest.mark.parametrize("law", COMBINED_SLIP_LAWS)
def test_every_law_inverts_its_forces(law):
    t = Tyre(combined_slip=law)
    rng = np.random.default_rng(3)
    alpha, kappa = rng.uniform(-0.12, 0.12, 500), rng.uniform(-0.1, 0.1, 500)
    fz = rng.uniform(1000.0, 8000.0, 500)
    a2, k2 = t.slips(*t.forces(alpha, kappa, fz), fz)
    np.testing.assert_allclose(a2, alpha, atol=1e-12)
    np.testing.assert_allclose(k2, kappa, atol=1e-12)


def test_an_unknown_law_is_refused():
    with pytest.raises(VehicleError, match="tyre combined_slip='circle': use one of similarity, independent, "
                                           "ellipse"):
        Tyre(combined_slip="circle")


def _sample() -> dict:
    return yaml.safe_load(sample_car_path().read_text())


def test_car_file_reads_and_writes_the_law():
    data = _sample()
    data["tyre"]["combined_slip"] = "ellipse"
    car = car_from_dict(data, where="FILE")
    assert car.tyre.combined_slip == "ellipse"
    assert car_from_dict(yaml.safe_load(car.to_yaml()), where="again") == car
    assert load_car(sample_car_path()).tyre.combined_slip == "similarity"


def test_car_file_with_a_bad_law_says_what_to_write():
    data = _sample()
    data["tyre"]["combined_slip"] = "kamm"
    with pytest.raises(CarFileError) as exc:
        car_from_dict(data, where="FILE")
    assert str(exc.value) == ("FILE: tyre.combined_slip: 'kamm' is not a combined-slip law; write one of "
                              "similarity, independent, ellipse (docs/car.md)")


def test_perturbations_scale_the_tyre_and_the_car():
    car = Car()
    assert perturbed_car(car, "peak_slip_angle", 1.15).tyre.peak_slip_angle == pytest.approx(0.17 * 1.15)
    assert perturbed_car(car, "stiffness_ratio", 0.85).tyre.stiffness_ratio == pytest.approx(1.6 * 0.85)
    aero = perturbed_car(car, "aero", 1.1)
    assert (aero.cla, aero.cda, aero.tyre) == (pytest.approx(4.95), pytest.approx(1.54), car.tyre)
    assert other_laws(car) == ["independent", "ellipse"]
    assert with_law(car, "ellipse").tyre.combined_slip == "ellipse"
    assert set(SOURCES) == set(PERTURBATIONS) | {"combined_slip"}
    assert len(PERTURBATIONS) == 7


def test_car_record_round_trips_and_names_differences(tmp_path):
    car = Car(mass=760.0)
    path = tmp_path / "car.yaml"
    car.to_yaml(path)
    rec = car_record(car, path)
    assert rec["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest() and rec["source"] == str(path)
    block = params_car_block([{"path": "x", "car": rec, "derived": {"fz_FL": "car", "fx_FL": "car"}}])
    assert block["derived_channels"] == ["fx_FL", "fz_FL"]
    assert params_car_block([{"path": "x"}]) is None
    assert recorded_car({"car": block}) == car
    assert recorded_car({}) is None
    with pytest.raises(CarFileError, match="p.yaml: car: expected a mapping with a `description`"):
        recorded_car({"car": [1]}, "p.yaml")
    other = dataclasses.replace(car, cla=4.0, tyre=dataclasses.replace(car.tyre, combined_slip="ellipse"))
    assert car_differences(car, other) == ["aero.cla", "tyre.combined_slip"]
    assert car_differences(car, car) == []


def test_annotate_parameters_adds_the_three_keys():
    data = {"corners": {"FL": {"parameters": {"p1": {"value": 0.7}}}}}
    report = {"perturbations": {"mass": 0.02}, "refits": 3, "combined_slip": {"described": "similarity",
                                                                              "others": []},
              "corners": {"FL": {"parameters": {"p1": {"input_spread": 0.1, "input_worst": 0.2,
                                                       "input_dominant": "mass", "value": 0.7}}}}}
    out = annotate_parameters(data, report)
    assert out["corners"]["FL"]["parameters"]["p1"] == {"value": 0.7, "input_spread": 0.1, "input_worst": 0.2,
                                                        "input_dominant": "mass"}
    assert out["car"]["input_uncertainty"]["refits"] == 3
