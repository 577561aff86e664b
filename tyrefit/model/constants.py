"""Physical constants of the tread/carcass model and reference parameter values.

Values are those of the reference paper (West & Limebeer 2020, Table A.4 for the
constants and Table 1 for the fitted p1-p3), converted to SI:

========  ================================  =====================  ==================
symbol    meaning                           paper                  here (SI)
========  ================================  =====================  ==================
m_t       tread mass                        0.5 kg                 0.5 kg
m_c       carcass mass, front / rear        9.5 / 11.5 kg          9.5 / 11.5 kg
c_t       tread heat capacity               2.4 kJ/(kg K)          2400 J/(kg K)
c_c       carcass heat capacity             1.6 kJ/(kg K)          1600 J/(kg K)
h_tt      tread-track conduction coeff.     12 kW/(m^2 K)          12000 W/(m^2 K)
c_w       contact-patch width, front/rear   0.20 / 0.22 m          0.20 / 0.22 m
a_cp      contact-patch length constant     0.056 "m/kN"           0.056 m per kN^0.7
alpha_c   reference slip angle              8 deg                  0.1396 rad
c_s1      sliding/non-sliding reference 1   0.3                    0.3
c_s2      sliding/non-sliding reference 2   0.8                    0.8
D         tyre diameter                     0.66 m                 0.66 m
W         tread width, front / rear         0.355 / 0.380 m        0.355 / 0.380 m
========  ================================  =====================  ==================

``a_cp`` multiplies ``Fz**0.7`` with Fz in kN (eq. 5), so its unit is m/kN^0.7:
a 4 kN wheel load gives a contact length of 0.056 * 4**0.7 = 0.147 m.

The paper's ambient (25 degC) and track (35 degC) temperatures are *inputs* of
the model, used as defaults when a file carries neither channel.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from functools import lru_cache
from importlib import resources

import numpy as np

from ..io.schema import CORNERS, FRONT

DEFAULT_AMBIENT_C = 25.0
DEFAULT_TRACK_C = 35.0


@dataclass(frozen=True)
class TyreConstants:
    """Fixed physical constants of one tyre (SI units, see module docstring)."""

    m_t: float = 0.5
    m_c: float = 9.5
    c_t: float = 2400.0
    c_c: float = 1600.0
    h_tt: float = 12000.0
    c_w: float = 0.20
    a_cp: float = 0.056
    alpha_c: float = math.radians(8.0)
    c_s1: float = 0.3
    c_s2: float = 0.8
    D: float = 0.66
    W: float = 0.355

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def vector(self) -> np.ndarray:
        return np.array([getattr(self, n) for n in self.names()], dtype=float)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def replace(self, **changes: float) -> "TyreConstants":
        return replace(self, **changes)


FRONT_CONSTANTS = TyreConstants()
REAR_CONSTANTS = TyreConstants(m_c=11.5, c_w=0.22, W=0.380)

#: units of the constants, for documentation and the parameter file
CONSTANT_UNITS = {
    "m_t": "kg", "m_c": "kg", "c_t": "J kg^-1 K^-1", "c_c": "J kg^-1 K^-1",
    "h_tt": "W m^-2 K^-1", "c_w": "m", "a_cp": "m kN^-0.7", "alpha_c": "rad",
    "c_s1": "1", "c_s2": "1", "D": "m", "W": "m",
}


def constants_for(corner: str) -> TyreConstants:
    """Table A.4 constants of the axle that ``corner`` belongs to."""
    if corner not in CORNERS:
        raise ValueError(f"unknown corner {corner!r}; expected one of {CORNERS}")
    return FRONT_CONSTANTS if corner in FRONT else REAR_CONSTANTS


#: Table 1 of the reference paper: fitted p1, p2, p3 per corner
TABLE1 = {
    "FL": {"p1": 0.7291, "p2": 0.0060, "p3": 252.53},
    "FR": {"p1": 0.5670, "p2": 0.0000, "p3": 263.48},
    "RL": {"p1": 0.5071, "p2": 0.0125, "p3": 174.93},
    "RR": {"p1": 0.6124, "p2": 0.0000, "p3": 181.38},
}


# ------------------------------------------------------------------ air
@lru_cache(maxsize=1)
def air_table() -> np.ndarray:
    """Rows of (temperature degC, conductivity W/(m K), kinematic viscosity m^2/s) at 1 atm."""
    text = resources.files("tyrefit.data").joinpath("air_properties_1atm.csv").read_text()
    rows = [line.split(",") for line in text.splitlines() if line and not line.startswith("#")]
    return np.array([[float(r[0]), float(r[1]), float(r[2])] for r in rows])


@lru_cache(maxsize=1)
def air_polynomials() -> tuple[np.ndarray, np.ndarray]:
    """Cubic least-squares fits of air conductivity and kinematic viscosity vs temperature.

    Smooth (infinitely differentiable) and within 0.03 % of the tabulated values
    over 0-200 degC (Cengel & Cimbala Table A-9).  Coefficients in numpy.polyval
    order, highest power first; temperature in degC.
    """
    t = air_table()
    return np.polyfit(t[:, 0], t[:, 1], 3), np.polyfit(t[:, 0], t[:, 2], 3)


#: plausible tyre temperatures [degC] for initial states (files, ``--start``, ``--carcass0``)
INITIAL_TEMP_RANGE_C = (-50.0, 250.0)
