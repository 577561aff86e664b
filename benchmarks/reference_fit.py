"""The fit an engineer would write by hand: numpy/forward Euler + scipy least_squares (trf, 2-point FD).

Same model (the paper's eqs. 1-14 with tyrefit's smoothing choices), same unknowns (p1, p2, p3,
initial carcass), same bounds and starting values as tyrefit's fit; written independently of
CasADi, so it also cross-checks the model.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from tyrefit.model.constants import air_polynomials, constants_for


def _smooth_abs(v, eps):
    return v * v / math.sqrt(v * v + eps * eps)


def simulate_euler(U: dict[str, np.ndarray], t: np.ndarray, corner: str, p1: float, p2: float, p3: float,
                   tread0: float, carcass0: float) -> np.ndarray:
    """Tread temperature at every sample, forward Euler at the data rate."""
    c = constants_for(corner)
    kpoly, npoly = air_polynomials()
    a_tot = math.pi * c.D * c.W
    L = 1.0 / (1.0 / c.D + 1.0 / c.W)
    speed, un, fx, fy, fz = U["speed"], U["wheel_vx"], U["fx"], U["fy"], U["fz"]
    alpha, kappa, tamb, ttrack = U["slip_angle"], U["slip_ratio"], U["ambient_temp"], U["track_temp"]
    n = t.size
    out = np.empty(n)
    tt, tc = tread0, carcass0
    mtct = c.m_t * c.c_t
    mccc = c.m_c * c.c_c
    for k in range(n):
        out[k] = tt
        if k == n - 1:
            break
        dt = t[k + 1] - t[k]
        a = alpha[k]
        a_sat = a / (1.0 + (a * a / 1.44) ** 4) ** 0.125
        una = _smooth_abs(un[k], 1e-3)
        q_frict = p1 * una * (_smooth_abs(fx[k] * kappa[k], 1.0) + _smooth_abs(fy[k] * math.tan(a_sat), 1.0))
        fzp = 0.5 * (fz[k] + math.sqrt(fz[k] * fz[k] + 1.0))
        cl = c.a_cp * (fzp / 1000.0) ** 0.7
        film = 0.5 * (tt + tamb[k])
        kair = ((kpoly[0] * film + kpoly[1]) * film + kpoly[2]) * film + kpoly[3]
        nu = ((npoly[0] * film + npoly[1]) * film + npoly[2]) * film + npoly[3]
        v = math.sqrt(speed[k] ** 2 + 0.01)
        h = kair / L * 0.0239 * (v * L / nu) ** 0.805
        q_conv = h * (a_tot - c.c_w * cl) * (tt - tamb[k])
        r = _smooth_abs(a, 1e-4) / c.alpha_c
        r = 0.5 * (r + 1.0 - math.sqrt((r - 1.0) ** 2 + 1e-4))
        acp = c.c_w * (c.c_s1 + (c.c_s2 - c.c_s1) * r) * cl
        q_tt = c.h_tt * acp * (tt - ttrack[k])
        q_tc = p3 * a_tot * (tc - tt)
        q_defl = p2 * una * fx[k] ** 2 / math.sqrt(fz[k] ** 2 + 2500.0)
        tt, tc = tt + dt * (q_frict - q_conv - q_tt + q_tc) / mtct, tc + dt * (q_defl - q_tc) / mccc
    return out


def fit_reference(tel, corner: str, start: dict[str, float], tread0: float, carcass0_guess: float):
    """scipy least_squares (method trf, default tolerances, 2-point differences) over simulate_euler."""
    cols = ("speed", "wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio", "ambient_temp", "track_temp")
    U = {}
    for b in cols:
        name = f"{b}_{corner}" if b in ("wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio") else b
        U[b] = tel.data[name].to_numpy(float) if name in tel.data else np.full(len(tel.data),
                                                                                tel.meta.constants.get(b, 25.0))
    t = tel.time
    rows = tel.mask("tread_temp", corner)
    meas = tel.channel("tread_temp", corner)[rows]

    def res(x):
        return simulate_euler(U, t, corner, x[0], x[1], x[2], tread0, x[3])[rows] - meas

    x0 = np.array([start["p1"], start["p2"], start["p3"], carcass0_guess])
    lo = np.array([0.0, 0.0, 1.0, -50.0])
    hi = np.array([1.0, 1.0, 5000.0, 250.0])
    sol = least_squares(res, np.clip(x0, lo + 1e-12, hi), bounds=(lo, hi), method="trf", jac="2-point")
    r = sol.fun
    return sol, float(np.sqrt(np.mean(r**2)))
