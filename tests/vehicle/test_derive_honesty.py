"""Derived inputs that are honest about the car (issue 25): the acceptance on a car and tyre written here.

The generating tyre is not tyrefit's: Pacejka pure-slip curves with their own B, C, E per direction, the slip
angle in radians (not tan), and no combined-slip law (each force from its own slip).  The logger records only
speed, the two accelerations, the wheel speeds and the treads (4 laps).  The car description is what a user
with published data for that tyre writes: the true car, the tyre's peak slips rounded (0.13 rad, 0.11), the
lateral curve's C = 1.3 and B*C ratio 2.0, and tyrefit's default combined-slip law (similarity).

One ``tyrefit fit --car --input-uncertainty --json`` run (17 refits) serves every test of the module; a second,
API run does the same with a body-slip sensor (and yaw rate and steering) logged as well.  The diagnosis of
that fit ranks the input candidates first; on a derived-input stint whose real cause is a missing heat
(written here, :class:`SunnySector`) it does not.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings

import casadi as ca
import numpy as np
import pytest
import yaml
from scipy.optimize import brentq
from typer.testing import CliRunner

from tyrefit import params
from tyrefit.cli import app
from tyrefit.derived_fit import input_uncertainty, motion_only
from tyrefit.fitting import fit
from tyrefit.io import load, write_csv
from tyrefit.io.schema import CORNERS
from tyrefit.race.grip import load_compound
from tyrefit.race.car_choice import CarMismatchWarning, car_summary, race_car
from tyrefit.race.errors import RaceError
from tyrefit.race.model import RaceModel
from tyrefit.synth.generator import generate
from tyrefit.diagnostics.diagnose import diagnose
from tyrefit.io.schema import DERIVE_INPUTS
from tyrefit.model import Parameter, Term
from tyrefit.vehicle import Car, Track, Tyre, load_car, write_car
from tyrefit.vehicle.derive import derive
from tyrefit.vehicle.uncertainty import LAW_KEY, PERTURBATIONS, TYRE_KEYS

LOGGED = ("accel_x", "accel_y", "wheel_speed")
WITH_BODY_SLIP = LOGGED + ("body_slip", "yaw_rate", "steering")


def _arg(b, e, x):
    return b * x - e * (b * x - np.arctan(b * x))


def _pure_inverse(b, c, e, share):
    size = np.minimum(np.abs(share), 1 - 1e-9)
    phi = np.tan(np.arcsin(size) / c)
    x = phi / b
    for _ in range(40):
        bx = b * x
        x = x - (_arg(b, e, x) - phi) / (b * ((1 - e) + e / (1 + bx * bx)))
    return np.sign(share) * x


@dataclasses.dataclass(frozen=True)
class PureSlipPacejka(Tyre):
    """Pacejka pure-slip curves per direction (alpha in rad), no combined-slip interaction."""

    by: float = 12.0
    cy: float = 1.3
    ey: float = -2.0
    bx: float = 11.0
    cx: float = 1.65
    ex: float = -0.5

    def forces(self, slip_angle, slip_ratio, fz, grip=1.0):
        d = self.peak_force(fz, grip)
        a, k = np.asarray(slip_angle, float), np.asarray(slip_ratio, float)
        return (np.sign(k) * d * np.sin(self.cx * np.arctan(_arg(self.bx, self.ex, np.abs(k)))),
                np.sign(a) * d * np.sin(self.cy * np.arctan(_arg(self.by, self.ey, np.abs(a)))))

    def slips(self, fx, fy, fz, grip=1.0):
        d = self.peak_force(fz, grip)
        safe = np.where(d > 0, d, 1.0)
        return (np.where(d > 0, _pure_inverse(self.by, self.cy, self.ey, np.asarray(fy) / safe), 0.0),
                np.where(d > 0, _pure_inverse(self.bx, self.cx, self.ex, np.asarray(fx) / safe), 0.0))


def _peak(b, c, e):
    return brentq(lambda x: _arg(b, e, x) - math.tan(math.pi / (2 * c)), 1e-6, 10.0)


TRUE_TYRE = PureSlipPacejka()
DESCRIBED = Car(tyre=Tyre(peak_slip_angle=0.13, peak_slip_ratio=0.11, shape=1.3, stiffness_ratio=2.0))


def test_the_generating_tyre_is_near_the_described_one_but_not_the_same():
    """Peak slips 0.129 rad and 0.112 (described: 0.13, 0.11); lateral B*C ratio 2.0; longitudinal C 1.65."""
    assert _peak(12.0, 1.3, -2.0) == pytest.approx(0.1286, abs=1e-3)
    assert _peak(11.0, 1.65, -0.5) == pytest.approx(0.112, abs=1e-3)
    assert 12.0 * 1.3 * _peak(12.0, 1.3, -2.0) == pytest.approx(2.0, abs=0.01)
    fx, fy = TRUE_TYRE.forces(0.05, -0.05, 4000.0)
    pure_fy = TRUE_TYRE.forces(0.05, 0.0, 4000.0)[1]
    assert fy == pure_fy  # no combined-slip interaction
    assert DESCRIBED.tyre.forces(0.05, -0.05, 4000.0)[1] < DESCRIBED.tyre.forces(0.05, 0.0, 4000.0)[1]


@pytest.fixture(scope="module")
def stint(tmp_path_factory):
    folder = tmp_path_factory.mktemp("honesty")
    path = folder / "stint.mcap"
    generate(4, seed=25, car=Car(tyre=TRUE_TYRE)).write(path, truth_file=False)
    tel = load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        true = fit(tel)
    bare = motion_only(tel, LOGGED)
    frame = bare.data.copy()
    for name in bare.measured.columns:  # sampled channels: empty where no reading
        frame[name] = frame[name].where(bare.measured[name])
    logger = folder / "logger.csv"
    write_csv(frame, logger)
    car_file = folder / "car.yaml"
    write_car(DESCRIBED, car_file, name="described from published tyre data")
    return {"folder": folder, "tel": tel, "true": true, "logger": logger, "car": car_file}


@pytest.fixture(scope="module")
def cli_fit(stint):
    folder = stint["folder"]
    out, js = folder / "derived.params.yaml", folder / "fit.json"
    res = CliRunner().invoke(app, ["fit", str(stint["logger"]), "--car", str(stint["car"]), "--input-uncertainty",
                                   "--json", str(js), "-o", str(out)])
    assert res.exit_code == 0, res.output
    return {"output": res.output, "params": out, "json": json.loads(js.read_text())}


@pytest.fixture(scope="module")
def body_slip_uncertainty(stint):
    return input_uncertainty(motion_only(stint["tel"], WITH_BODY_SLIP), DESCRIBED).to_dict()


def test_cli_reports_17_refits_with_the_tyre_sources_and_the_dominant_one(cli_fit):
    out = " ".join(cli_fit["output"].split())  # the console wraps long lines
    assert "[[Input uncertainty]] 17 refits under perturbed car and tyre parameters" in out
    assert "peak_slip_angle +-15 %, peak_slip_ratio +-20 %, stiffness_ratio +-15 %" in out
    assert "combined slip similarity against independent, ellipse" in out
    unc = cli_fit["json"]["input_uncertainty"]
    assert unc["refits"] == 1 + 2 * len(PERTURBATIONS) + 2 == 17
    for c in CORNERS:
        e = unc["corners"][c]["parameters"]["p1"]
        assert e["input_dominant"] == max(e["half_ranges"], key=e["half_ranges"].get)
        assert f" {c} p1 " in out and f"dominant {e['input_dominant']} +/- " in out


def test_truth_lies_inside_the_reported_input_worst_on_every_corner(stint, cli_fit):
    unc = cli_fit["json"]["input_uncertainty"]
    for c in CORNERS:
        for n in ("p1", "p3"):
            e = unc["corners"][c]["parameters"][n]
            truth = stint["true"][c].params[n].value
            assert abs(e["value"] - truth) <= e["input_worst"], (c, n, e["value"], truth, e["input_worst"])
            assert e["input_spread"] <= e["input_worst"]


@pytest.mark.xfail(strict=True, reason="measured: p1's input_worst is 44 % of p1 on FL and 46 % on RL (18-30 % "
                                       "on FR, RR); aero +-10 % alone moves FL p1 by +-15 % (docs/car.md)")
def test_input_worst_band_is_at_most_40_percent_of_p1(cli_fit):
    unc = cli_fit["json"]["input_uncertainty"]
    for c in CORNERS:
        e = unc["corners"][c]["parameters"]["p1"]
        assert e["input_worst"] <= 0.40 * e["value"], (c, e["input_worst"] / e["value"])


@pytest.mark.xfail(strict=True, reason="measured: with the tyre described from its published data, aero "
                                       "(+-10 %) dominates p1's spread on every corner; the tyre dominates p3's "
                                       "on FL and FR (docs/car.md)")
def test_the_tyre_dominates_p1s_spread(cli_fit):
    unc = cli_fit["json"]["input_uncertainty"]
    tyre = set(TYRE_KEYS) | {LAW_KEY}
    assert all(unc["corners"][c]["parameters"]["p1"]["input_dominant"] in tyre for c in CORNERS)


def test_parameter_file_records_the_car_and_each_parameters_input_uncertainty(stint, cli_fit):
    data = yaml.safe_load(cli_fit["params"].read_text())
    assert data["car"]["sha256"] == hashlib.sha256(stint["car"].read_bytes()).hexdigest()
    assert data["car"]["source"] == str(stint["car"])
    assert len(data["car"]["derived_channels"]) == 24 and "slip_angle_FL" in data["car"]["derived_channels"]
    assert data["car"]["input_uncertainty"]["refits"] == 17
    unc = cli_fit["json"]["input_uncertainty"]
    for c in CORNERS:
        for n in ("p1", "p2", "p3"):
            entry, e = data["corners"][c]["parameters"][n], unc["corners"][c]["parameters"][n]
            assert entry["input_spread"] == pytest.approx(e["input_spread"], rel=1e-12)
            assert entry["input_worst"] == pytest.approx(e["input_worst"], rel=1e-12)
            assert entry["input_dominant"] == e["input_dominant"]
    pf = params.load(cli_fit["params"])
    assert pf.car() == load_car(stint["car"]) == DESCRIBED
    assert cli_fit["json"]["sources"][0]["car"]["sha256"] == data["car"]["sha256"]


def test_race_uses_the_recorded_car_and_warns_naming_the_keys_of_another(cli_fit):
    pf = params.load(cli_fit["params"])
    model = RaceModel(pf, load_compound("supersoft"), wear=False)
    assert model.car == DESCRIBED and model.car != Car()
    assert model.car_info["source"] == f"recorded in {pf.source}"
    other = dataclasses.replace(DESCRIBED, mass=760.0, tyre=dataclasses.replace(DESCRIBED.tyre, peak_slip_angle=0.15))
    with pytest.warns(CarMismatchWarning) as caught:
        car, info = race_car(pf, other, source="other.yaml")
    assert len(caught) == 1
    assert str(caught[0].message) == (f"the race uses other.yaml, not the car {pf.source} was fitted with; they differ "
                                      "in mass, tyre.peak_slip_angle; the fitted p1-p3 belong to the recorded car's "
                                      "slips")
    assert car is other and info["differs_in"] == ["mass", "tyre.peak_slip_angle"]


def test_a_race_run_from_the_parameter_file_races_the_recorded_car(cli_fit, tmp_path):
    """``tyrefit race`` with no --car: the race it solves and writes is that of the car the fit derived with."""
    out = tmp_path / "race"
    res = CliRunner().invoke(app, ["race", "--params", str(cli_fit["params"]), "--laps", "1", "--grid", "50",
                                   "--no-wear", "--check", "0", "-o", str(out)])
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load((out / "race.yaml").read_text())
    pf = params.load(cli_fit["params"])
    assert doc["car"]["source"] == f"recorded in {pf.source}" and doc["car"]["differs_in"] == []
    assert doc["car"]["sha256"] == car_summary(DESCRIBED)["sha256"] != car_summary(Car())["sha256"]
    assert len(doc["laps"]) == 1


def test_race_refuses_a_slip_law_it_has_no_smooth_inverse_for(cli_fit):
    pf = params.load(cli_fit["params"])
    ellipse = dataclasses.replace(DESCRIBED, tyre=dataclasses.replace(DESCRIBED.tyre, combined_slip="ellipse"))
    with pytest.warns(CarMismatchWarning), pytest.raises(RaceError) as exc:
        race_car(pf, ellipse)
    assert str(exc.value) == ("the car's tyre uses combined_slip: ellipse, but the race optimiser has a smooth slip "
                              "inverse only for similarity; a p1 fitted with ellipse slips does not carry over to "
                              "another law. Refit with `combined_slip: similarity` in the car file (docs/car.md) to "
                              "race these parameters")


def test_body_slip_narrows_p1s_input_band_3_fold_on_the_fronts_and_keeps_the_truth(stint, cli_fit,
                                                                                   body_slip_uncertainty):
    """Every slip angle kinematic and every slip ratio from a wheel speed: the tyre is not used, so its ranges
    and the laws are not refitted (9 refits) and count 0."""
    assert body_slip_uncertainty["refits"] == 9
    assert body_slip_uncertainty["not_refitted"] == [*TYRE_KEYS, LAW_KEY]
    plain = cli_fit["json"]["input_uncertainty"]["corners"]
    for c in CORNERS:
        e = body_slip_uncertainty["corners"][c]["parameters"]["p1"]
        truth = stint["true"][c].params["p1"].value
        assert abs(e["value"] - truth) <= e["input_worst"], (c, e["value"], truth, e["input_worst"])
        if c in ("FL", "FR"):
            assert e["input_worst"] * 3 <= plain[c]["parameters"]["p1"]["input_worst"], c


class SunnySector(Term):
    """A missing heat: sun on one part of the lap, q_sun (1 + cos(2 pi s / L)) / 2."""

    name = "sunny_sector"
    into = {"tread": +1}
    parameters = (Parameter("q_sun", 0.0, (0.0, 5e3), "W", "heat where the sun is"),)

    def heat(self, x):
        return x.p("q_sun") * (1 + ca.cos(2 * ca.pi * x.u("distance") / Track.catalunya().length)) / 2


@pytest.fixture(scope="module")
def tyre_diagnosis(stint, cli_fit):
    der = derive(load(stint["logger"], inputs=DERIVE_INPUTS), DESCRIBED)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return diagnose(der, params.load(cli_fit["params"]), stability=False, refit_top=1,
                        discover=stint["folder"] / "found")


def test_input_candidates_rank_first_when_the_tyre_is_the_cause(tyre_diagnosis):
    for c, cd in tyre_diagnosis.corners.items():
        lead = cd.candidates[0]
        assert lead.kind == "input" and lead.name in ("slip_scale_ratio", "slip_angle_offset", "load_split_lr",
                                                      "load_split_fr"), (c, [x.name for x in cd.candidates[:3]])
        assert lead.to_dict()["kind"] == "input"
        assert cd.advice[0].startswith("the error may come from the derived "), cd.advice
        assert "not from missing physics" in cd.advice[0] and cd.advice[0] in cd.reasoning
        assert not any(a.startswith(f"add {lead.name}") for a in cd.advice)
        assert cd.discovered is None
        assert cd.advice[-1] == (f"discovery skipped: {lead.name}, an input candidate, explains the error "
                                 "(estimated inputs: fx, fy, fz, slip_angle, slip_ratio, wheel_vx)")
    fl = tyre_diagnosis.corners["FL"].candidates[0]
    assert fl.name == "slip_scale_ratio"
    assert tyre_diagnosis.corners["FL"].advice[0].startswith(
        "the error may come from the derived slip angle (tyre model), not from missing physics: slip_scale_ratio")


def test_input_candidates_do_not_rank_first_when_a_heat_is_missing(tmp_path):
    path = tmp_path / "sunny.mcap"
    generate(3, seed=26, extra_terms=[(SunnySector(), {"q_sun": 400.0})]).write(path, truth_file=False)
    tel = load(path)
    der = derive(motion_only(tel, LOGGED), Car())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        diag = diagnose(der, fit(der), stability=False, refit_top=1)
    for c, cd in diag.corners.items():
        names = [x.name for x in cd.candidates]
        assert cd.candidates[0].kind == "effect", (c, names[:3])
        assert {"slip_scale_ratio", "load_split_lr"} <= set(names)  # offered, but behind the effect
        assert not cd.advice[0].startswith("the error may come from the derived"), cd.advice
