"""Heat flows against values computed by hand at a stated operating point.

Operating point (front-left corner, Table A.4 front constants):
T_tread = 90 degC, T_carc = 85 degC, u = u_n = 50 m/s, Fx = 2000 N, Fy = 6000 N,
Fz = 4000 N, alpha = 0.05 rad, kappa = 0.04, T_amb = 25 degC, T_track = 35 degC,
p1 = 0.7291, p2 = 0.0060, p3 = 252.53 W/(m^2 K) (Table 1, FL).
"""

import math

import numpy as np
import pytest

from tyrefit.model import ThermalModel, TyreConstants, constants_for
from tyrefit.model.constants import air_table

OP = dict(speed=50.0, wheel_vx=50.0, fx=2000.0, fy=6000.0, fz=4000.0, slip_angle=0.05, slip_ratio=0.04,
          ambient_temp=25.0, track_temp=35.0)
PARAMS = dict(p1=0.7291, p2=0.0060, p3=252.53)


@pytest.fixture(scope="module")
def built():
    return ThermalModel().build()


def flows_at(built, x=(90.0, 85.0), corner="FL", **over):
    op = {**OP, **over}
    u = [op[n] for n in built.input_names]
    p = built.param_vector(PARAMS)
    q = np.asarray(built.flows(list(x), u, p, built.constants(corner))).ravel()
    return dict(zip(built.term_names, q)), np.asarray(built.rhs(list(x), u, p, built.constants(corner))).ravel()


def test_friction_by_hand(built):
    # tan(0.05) = 0.0500417; 2000*0.04 + 6000*0.0500417 = 80 + 300.250 = 380.250 N
    # Q = 0.7291 * 50 m/s * 380.250 N = 13862.0 W
    q, _ = flows_at(built)
    assert q["friction"] == pytest.approx(13862.0, rel=1e-4)


def test_convection_by_hand(built):
    # A_tot = pi*0.66*0.355 = 0.736075 m^2; c_l = 0.056*4^0.7 = 0.147785 m
    # A_conv = 0.736075 - 0.20*0.147785 = 0.706518 m^2; L = 1/(1/0.66+1/0.355) = 0.230838 m
    # film 57.5 degC: k = 0.02735 + 0.75*(0.02808-0.02735) = 0.0278975 W/(m K)
    #                 nu = 1.798e-5 + 0.75*(1.896e-5-1.798e-5) = 1.87150e-5 m^2/s
    # Re = 50*0.230838/1.8715e-5 = 6.16725e5; Re^0.805 = 4.5826e4
    # h = 0.0278975/0.230838 * 0.0239 * 4.5826e4 = 132.36 W/(m^2 K)
    # Q = 132.36 * 0.706518 * (90-25) = 6078.6 W
    q, _ = flows_at(built)
    assert q["convection"] == pytest.approx(6078.6, rel=1e-3)
    # independent re-computation from the tabulated air data (linear interpolation)
    tab = air_table()
    k = np.interp(57.5, tab[:, 0], tab[:, 1])
    nu = np.interp(57.5, tab[:, 0], tab[:, 2])
    L = 1 / (1 / 0.66 + 1 / 0.355)
    h = k / L * 0.0239 * (50 * L / nu) ** 0.805
    a_conv = math.pi * 0.66 * 0.355 - 0.20 * 0.056 * 4.0**0.7
    assert q["convection"] == pytest.approx(h * a_conv * 65.0, rel=5e-4)


def test_track_conduction_by_hand(built):
    # c_s = 0.3 + (0.8-0.3)*0.05/0.139626 = 0.479049; A_cp = 0.20*0.479049*0.147785 = 0.0141592 m^2
    # Q = 12000 * 0.0141592 * (90-35) = 9345.1 W
    q, _ = flows_at(built)
    assert q["track_conduction"] == pytest.approx(9345.1, rel=1e-4)


def test_tread_carcass_and_deflection_by_hand(built):
    # Q_cond.TC = 252.53 * 0.736075 * (85-90) = -929.40 W (heat flows tread -> carcass)
    # Q_defl = 0.006 * 50 * 2000^2 / 4000 = 300.0 W
    q, _ = flows_at(built)
    assert q["tread_carcass"] == pytest.approx(-929.40, rel=1e-4)
    assert q["deflection"] == pytest.approx(300.0, rel=1e-3)


def test_balances_by_hand(built):
    # dT_tread/dt = (13862.0 - 6078.6 - 9345.1 + (-929.40)) / (0.5*2400) = -2491.1/1200 = -2.0759 K/s
    # dT_carc/dt  = (300.0 - (-929.40)) / (9.5*1600) = 0.080882 K/s
    _, xdot = flows_at(built)
    assert xdot[0] == pytest.approx(-2.0759, rel=1e-3)
    assert xdot[1] == pytest.approx(0.080882, rel=1e-3)


def test_saturate_option_holds_non_sliding_share_at_c_s2_beyond_reference():
    # c_s_beyond_alpha_c=saturate: c_s held at c_s2 = 0.8 past alpha_c = 8 deg
    sat = ThermalModel(options={"c_s_beyond_alpha_c": "saturate"}).build()
    q1, _ = flows_at(sat, slip_angle=0.2)
    q2, _ = flows_at(sat, slip_angle=0.4)
    a_cp_sat = 0.20 * 0.8 * 0.056 * 4.0**0.7
    assert q1["track_conduction"] == pytest.approx(12000 * a_cp_sat * 55, rel=1e-3)
    assert q2["track_conduction"] == pytest.approx(q1["track_conduction"], rel=1e-4)
    q3, _ = flows_at(sat, slip_angle=-0.05)
    assert q3["track_conduction"] == pytest.approx(9345.1, rel=1e-4)


def test_rear_constants_change_carcass_capacity(built):
    # rear: m_c = 11.5 kg, c_w = 0.22 m, W = 0.380 m (Table A.4)
    assert constants_for("RL") == TyreConstants(m_c=11.5, c_w=0.22, W=0.380)
    q, xdot = flows_at(built, corner="RR")
    a_tot = math.pi * 0.66 * 0.380
    assert q["tread_carcass"] == pytest.approx(252.53 * a_tot * (85 - 90), rel=1e-6)
    assert xdot[1] == pytest.approx((q["deflection"] - q["tread_carcass"]) / (11.5 * 1600), rel=1e-9)


def test_signs_hot_tread_loses_heat_to_cold_track_and_air(built):
    q, _ = flows_at(built, x=(110.0, 100.0), track_temp=20.0, ambient_temp=15.0)
    assert q["track_conduction"] > 0 and q["convection"] > 0  # both are losses of the tread
    q, xdot = flows_at(built, x=(20.0, 20.0), track_temp=45.0, ambient_temp=30.0, fx=0.0, fy=0.0)
    assert q["track_conduction"] < 0 and q["convection"] < 0  # a cold tread gains from track and air
    assert xdot[0] > 0


def test_carcass_warmer_than_tread_heats_the_tread(built):
    q, xdot = flows_at(built, x=(60.0, 90.0), fx=0.0, fy=0.0, track_temp=60.0, ambient_temp=60.0)
    assert q["tread_carcass"] > 0
    assert xdot[0] > 0 and xdot[1] < 0


def test_slip_angle_beyond_reference_follows_eq10_up_to_a_full_contact_patch(built):
    # eq. 10 as printed: c_s = 0.3 + 0.5*0.2/0.139626 = 1.0162 at 0.2 rad, capped smoothly at 1
    q1, _ = flows_at(built, slip_angle=0.2)
    q2, _ = flows_at(built, slip_angle=0.4)
    a_cp_full = 0.20 * 1.0 * 0.056 * 4.0**0.7
    assert q1["track_conduction"] == pytest.approx(12000 * a_cp_full * 55, rel=1e-3)
    assert q1["track_conduction"] <= 12000 * a_cp_full * 55
    assert q2["track_conduction"] == pytest.approx(12000 * a_cp_full * 55, rel=1e-4)
    # below the cap the line holds beyond alpha_c: c_s = 0.3 + 0.5*0.16/0.139626 = 0.872958
    q4, _ = flows_at(built, slip_angle=0.16)
    assert q4["track_conduction"] == pytest.approx(12000 * 0.20 * 0.872958 * 0.056 * 4.0**0.7 * 55, rel=1e-4)
    # negative slip angle: |alpha| is used
    q3, _ = flows_at(built, slip_angle=-0.05)
    assert q3["track_conduction"] == pytest.approx(9345.1, rel=1e-4)
