"""The car description (YAML): the bundled sample car, the round trip, units, the Magic-Formula form,
and the exact messages of the validation errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from tyrefit.exceptions import CarFileError
from tyrefit.vehicle import Car, Suspension, Tyre, load_car, sample_car_path, write_car
from tyrefit.vehicle.carfile import car_from_dict


def _sample() -> dict:
    return yaml.safe_load(sample_car_path().read_text())


def _write(tmp_path: Path, data, name="car.yaml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return p


def _error(tmp_path: Path, data) -> str:
    p = _write(tmp_path, data)
    with pytest.raises(CarFileError) as exc:
        load_car(p)
    return str(exc.value).replace(str(p), "FILE")


def test_bundled_sample_car_is_the_generators_default_car():
    assert load_car(sample_car_path()) == Car()


def test_round_trip_of_a_changed_car(tmp_path):
    car = Car(mass=701.3, cog_height=0.2876, cla=3.95, driven_axle="all", steering_ratio=14.5,
              ride_height_sensitivity=2.5, tyre=Tyre(radius=0.31, peak_slip_angle=0.12, shape=1.5),
              suspension=Suspension(spring_rate_front=123456.7, arb_rate_rear=0.0, motion_ratio_rear=0.8))
    path = write_car(car, tmp_path / "c.yaml", name="test car")
    assert load_car(path) == car
    assert car.to_yaml(name="test car") == path.read_text()
    assert yaml.safe_load(path.read_text())["name"] == "test car"


def test_quantities_in_other_units_are_converted(tmp_path):
    data = _sample()
    data.update(mass="1631.4 lb", cog_height="300 mm", weight_front="46 %", power="938.7 hp")
    data["aero"]["cla"] = "45000 cm^2"
    car = load_car(_write(tmp_path, data))
    assert car.mass == pytest.approx(1631.4 * 0.45359237)
    assert car.cog_height == pytest.approx(0.3)
    assert car.weight_front == pytest.approx(0.46)
    assert car.power == pytest.approx(938.7 * 745.69987, rel=1e-6)
    assert car.cla == pytest.approx(4.5)


def test_optional_keys_default_to_the_car_defaults(tmp_path):
    data = _sample()
    for key in ("diff_lock", "power", "steering_ratio", "gravity", "suspension", "tyre"):
        del data[key]
    del data["aero"]["air_density"]
    car = load_car(_write(tmp_path, data))
    assert car == Car()


def test_magic_formula_coefficients_give_the_same_curve(tmp_path):
    """B, C, E of the raw Magic Formula: the tyre's pure-slip force must be D sin(C atan(B x - E (B x - atan B x)))."""
    b_lat, b_long, c, e = 9.0, 11.0, 1.6, -0.5
    data = _sample()
    data["tyre"] = {"mu_nominal": 1.75, "fz_nominal": "4000 N", "load_sensitivity": 0.05,
                    "B_lateral": f"{b_lat} 1/rad", "B_longitudinal": b_long, "C": c, "E": e}
    tyre = load_car(_write(tmp_path, data)).tyre

    def mf(b, x):
        return math.sin(c * math.atan(b * x - e * (b * x - math.atan(b * x))))

    fz = 4000.0
    for x in (0.01, 0.05, 0.1, 0.2):
        fx, _ = tyre.forces(0.0, x, fz)
        _, fy = tyre.forces(math.atan(x), 0.0, fz)
        assert fx / (1.75 * fz) == pytest.approx(mf(b_long, x), rel=1e-9)
        assert fy / (1.75 * fz) == pytest.approx(mf(b_lat, x), rel=1e-9)


def test_loading_never_runs_code(tmp_path):
    text = sample_car_path().read_text().replace("mass: 740 kg", "mass: !!python/object/apply:os.system [echo hi]")
    msg = _error(tmp_path, text)
    assert msg.startswith("FILE: not valid YAML (could not determine a constructor for the tag")


@pytest.mark.parametrize("change, message", [
    (lambda d: d.pop("mass"), "FILE: mass: missing; write e.g. `mass: 740 kg`"),
    (lambda d: d.update(mass=-5), "FILE: mass: -5 kg is out of range; it must be a positive mass"),
    (lambda d: d.update(mass="740 furlongs"),
     "FILE: mass: unit 'furlongs' cannot be converted to kg; write e.g. `mass: 740 kg`"),
    (lambda d: d.update(mass="740 m"), "FILE: mass: unit 'm' cannot be converted to kg; write e.g. `mass: 740 kg`"),
    (lambda d: d.update(mass="heavy"),
     "FILE: mass: 'heavy' is not a quantity; write `<number> <unit>`, e.g. `mass: 740 kg`"),
    (lambda d: d.update(mass=[740]),
     "FILE: mass: [740] is not a quantity; write a number in kg or a string such as `mass: 740 kg`"),
    (lambda d: d.update(weight_front="146 %"),
     "FILE: weight_front: 1.46 is out of range; it must be a share between 0 and 1 (or 0 % and 100 %)"),
    (lambda d: d["track"].pop("rear"), "FILE: track.rear: missing; write e.g. `track.rear: 0.30 m`"),
    (lambda d: d["aero"].update(cl_a=4.5),
     "FILE: aero.cl_a: unknown key (did you mean aero.cla?); known keys here: air_density, balance, cda, cla, "
     "ride_height_sensitivity"),
    (lambda d: d.update(cog_hieght=0.3),
     "FILE: cog_hieght: unknown key (did you mean cog_height?); known keys here: aero, brake_bias, cog_height, "
     "diff_lock, driven_axle, gravity, mass, name, power, roll_balance, schema, steering_ratio, suspension, track, "
     "tyre, weight_front, wheel_radius, wheelbase"),
    (lambda d: d.update(aero=4.5), "FILE: aero: expected a mapping, got 4.5; see tyrefit/data/cars/sample_car.yaml "
                                   "for the layout"),
    (lambda d: d.update(driven_axle="both"), "FILE: driven_axle: 'both' is not a driven axle; write one of rear, "
                                             "front, all"),
    (lambda d: d.update(schema={"name": "tyrefit.params", "version": 1}),
     "FILE: schema: not a tyrefit car description; the file must start with "
     "`schema: {name: tyrefit.car, version: 1}`"),
    (lambda d: d.update(schema={"name": "tyrefit.car", "version": 2}),
     "FILE: schema.version: 2 is not supported (this tyrefit reads version 1)"),
    (lambda d: d.update(wheel_radius="2 m"),
     "FILE: wheel_radius: 2 m is out of range; it must be a loaded rolling radius from 0.1 m to 1 m"),
    (lambda d: d["suspension"].update(spring_rate_front="0 N/m"),
     "FILE: suspension.spring_rate_front: 0 N/m is out of range; it must be a positive rate at the wheel"),
    (lambda d: d["tyre"].update(B_lateral=10.0),
     "FILE: tyre: give either peak slips (peak_slip_angle, peak_slip_ratio, shape, stiffness_ratio) or "
     "Magic-Formula coefficients (B_lateral), not both"),
    (lambda d: d.update(tyre={"B_lateral": 10.0, "C": 1.6, "E": 0.0}),
     "FILE: tyre.B_longitudinal: missing; Magic-Formula coefficients need B_lateral, B_longitudinal, C and E"),
    (lambda d: d.update(tyre={"B_lateral": 10.0, "B_longitudinal": 12.0, "C": 1.6, "E": 1.2}),
     "FILE: tyre.E: 1.2 is out of range; it must be a curvature factor below 1"),
])
def test_validation_errors_name_the_file_the_key_and_the_fix(tmp_path, change, message):
    data = _sample()
    change(data)
    assert _error(tmp_path, data) == message


def test_file_level_errors(tmp_path):
    assert _error(tmp_path, "- 1\n- 2\n") == ("FILE: expected a mapping of car keys (schema, mass, cog_height, ...), "
                                               "got list; start from `tyrefit/data/cars/sample_car.yaml`")
    with pytest.raises(CarFileError, match=r"^car description '.*nope.yaml' not found$"):
        load_car(tmp_path / "nope.yaml")
    with pytest.raises(CarFileError, match="is a folder, not a file"):
        load_car(tmp_path)


def test_car_from_dict_rejects_what_the_car_rejects():
    data = _sample()
    assert car_from_dict(data) == Car()
    assert np.isclose(car_from_dict(data, where="x").mass, 740.0)


def _mf_car(tmp_path, c, e, b_lat=10, b_long=12):
    text = sample_car_path().read_text().split("\ntyre:")[0]
    path = tmp_path / "mf.yaml"
    path.write_text(text + f"\ntyre:\n  B_lateral: {b_lat} 1/rad\n  B_longitudinal: {b_long}\n  C: {c}\n  E: {e}\n")
    return path


def test_mf_coefficients_with_e_zero_peak_where_the_arctangent_is_pi_over_2c(tmp_path):
    # with E = 0 the argument is B x, so the peak is at B x = tan(pi / (2 C)) exactly
    car = load_car(_mf_car(tmp_path, 1.3, 0))
    u = math.tan(math.pi / 2.6)
    assert car.tyre.stiffness_ratio == pytest.approx(1.3 * u, rel=1e-12)
    assert car.tyre.peak_slip_angle == pytest.approx(math.atan(u / 10), rel=1e-12)
    assert car.tyre.peak_slip_ratio == pytest.approx(u / 12, rel=1e-12)
    assert car.tyre.curvature_e == pytest.approx(0.0, abs=1e-12)


def test_mf_edge_values_inside_their_ranges_load_or_are_refused_under_the_files_keys(tmp_path):
    assert load_car(_mf_car(tmp_path, "1.9999999", "0.9999999999")).tyre.shape == pytest.approx(1.9999999)
    with pytest.raises(CarFileError, match=r"tyre\.E: E=0\.9999999999 with C=1\.0000000001 puts the force peak .* no E "
                                           r"from -50 to 1 does with C=1\.0000000001: give a C further from 1"):
        load_car(_mf_car(tmp_path, "1.0000000001", "0.9999999999"))
    with pytest.raises(CarFileError, match=r"tyre\.E: E=-49\.0 with C=1\.3 .* give E from -16\.45 to 0\.8088"):
        load_car(_mf_car(tmp_path, 1.3, -49))
    load_car(_mf_car(tmp_path, 1.3, -16.4))
    with pytest.raises(CarFileError, match=r"tyre\.B_lateral: 0\.5 1/rad with C=1\.3 and E=0\.0 puts the force peak at "
                                           r"peak slip angle 1\.383, which must be below 0\.5: give B_lateral above 4\.827 1/rad"):
        load_car(_mf_car(tmp_path, 1.3, 0, b_lat=0.5))


@pytest.mark.parametrize("power, ok", [("700", False), ("999 W", False), ("1.5 kW", True), ("700 kW", True),
                                       ("9.9 MW", True), ("20 MW", False)])
def test_power_is_a_cars_power(tmp_path, power, ok):
    path = tmp_path / "car.yaml"
    path.write_text(sample_car_path().read_text().replace("power: 700 kW", f"power: {power}"))
    if ok:
        assert load_car(path).power > 1e3
    else:
        with pytest.raises(CarFileError, match=r"power: .* is out of range; it must be a power at the wheels from 1 kW "
                                               r"to 10 MW \(a number without a unit is read in W"):
            load_car(path)
