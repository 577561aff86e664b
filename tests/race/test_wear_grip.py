"""Wear rate (eqs. 15-17) and grip surface: known values, smoothness, compounds from YAML."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tyrefit.race.grip import CompoundError, GripModel, compound_figure, compound_names, load_compound
from tyrefit.race.wear import TABLE_A3, WearModel


def test_wear_rate_hand_computed():
    w = TABLE_A3
    # abrasion at Q = Q_ref is w_p1; graining 20 degC below t_tp: w_g1 * 20^2 (+ the smoothing, < 1e-6)
    assert w.abrasion(150e3) == pytest.approx(0.09, abs=0.09 * 1e-2 ** 1.6)
    # the smoothed abrasion stays within w_p1 delta^w_p2 (delta = 1e-2) of the power law of eq. 15
    q = np.linspace(0.0, 300e3, 3001)
    exact = 0.09 * (q / 150e3) ** 1.6
    assert np.max(np.abs(w.abrasion(q) - exact)) <= 0.09 * 1e-2 ** 1.6 * (1 + 1e-9)
    assert np.max(np.abs(w.abrasion(q) - exact)) > 0.5 * 0.09 * 1e-2 ** 1.6
    assert w.graining(80.0) == pytest.approx(0.4e-5 * 400, rel=3e-3)  # pos(20) = 20.0125
    assert w.blistering(80.0) < 1e-8
    assert w.blistering(110.0) == pytest.approx(0.8e-5 * 100, rel=6e-3)  # pos(10) = 10.025
    assert abs(w.abrasion(0.0)) < 1e-20
    assert w.rate(100.0, 0.0) == pytest.approx(0.25 * (0.4e-5 + 0.8e-5), rel=1e-6)  # pos(0) = sqrt(eps)/2
    assert w.scaled(3.0).rate(80.0, 5e3) == pytest.approx(3.0 * w.rate(80.0, 5e3))


def test_wear_is_smooth_in_casadi():
    T, Q = ca.SX.sym("T"), ca.SX.sym("Q")
    r = TABLE_A3.rate(T, Q)
    H = ca.Function("H", [T, Q], [ca.hessian(r, ca.vertcat(T, Q))[0]])
    for t, q in [(100.0, 0.0), (60.0, 0.0), (130.0, 2e5)]:
        assert np.all(np.isfinite(np.asarray(H(t, q))))


def test_bad_wear_constants():
    from tyrefit.exceptions import ModelError

    with pytest.raises(ModelError, match="out of range"):
        WearModel(w_p2=-1)
    with pytest.raises(ModelError, match="unknown wear constant"):
        WearModel.from_mapping({"w_p3": 1})


def test_grip_window_and_wear_curve():
    g = load_compound("supersoft").grip
    w_pk = g.wear_at_peak
    assert 0 < w_pk < g.life_mm
    inside = g.factor(np.linspace(90, 105, 16), w_pk)
    assert np.all(inside > 0.999)  # within 1e-3 at the window edges (the smooth pos), 1e-5 inside
    assert g.factor(60.0, w_pk) < g.factor(80.0, w_pk) < 1.0      # cold side
    assert g.factor(130.0, w_pk) < g.factor(115.0, w_pk) < 1.0    # hot side
    assert g.wear_factor(0.0) < 1.0                                 # uncured when new
    w = np.linspace(w_pk, 1.2 * g.life_mm, 200)
    slope = np.diff(g.wear_factor(w))
    assert np.all(slope < 0) and slope[-1] < 3 * slope[0]           # degrades, faster at the end
    T, W = ca.SX.sym("T"), ca.SX.sym("W")
    f = ca.Function("f", [T, W], [g.factor(T, W)])
    assert float(f(70.0, 1.0)) == pytest.approx(g.factor(70.0, 1.0))


def test_compounds_bundled_and_from_file(tmp_path):
    names = compound_names()
    assert {"supersoft", "medium"} <= set(names)
    ss, md = load_compound("supersoft"), load_compound("medium")
    assert md.grip.t_lo > ss.grip.t_lo and md.grip.t_hi > ss.grip.t_hi
    assert md.wear.rate(80.0, 2e4) < ss.wear.rate(80.0, 2e4)
    assert (ss.grip.t_lo, ss.grip.t_hi) == (90.0, 105.0)
    p = tmp_path / "c.yaml"
    p.write_text("name: x\ngrip: {window_C: [80, 95]}\nwear: {w_p1: 0.05}\n")
    c = load_compound(p)
    assert c.grip.t_lo == 80 and c.wear.w_p1 == 0.05


@pytest.mark.parametrize("text, match", [
    ("name: x\ngrip: {window_C: [80]}\nwear: {}\n", "window_C"),
    ("name: x\ngrip: {bogus: 1}\nwear: {}\n", "unknown grip key"),
    ("name: x\ngrip: {}\n", "missing key 'wear'"),
    ("name: x\ngrip: {floor: 2}\nwear: {}\n", "out of range"),
    ("[1, 2", "not valid YAML"),
])
def test_bad_compound_files(tmp_path, text, match):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(CompoundError, match=match):
        load_compound(p)


def test_unknown_compound():
    with pytest.raises(CompoundError, match="unknown compound 'ultrasoft'"):
        load_compound("ultrasoft")


def test_compound_figure(tmp_path):
    from tyrefit.report.plots import save

    fig = compound_figure([load_compound("supersoft"), load_compound("medium")])
    assert save(fig, tmp_path / "g.png").stat().st_size > 1000
