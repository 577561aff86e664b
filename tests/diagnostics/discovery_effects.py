"""Effects outside every library of discovery, written as physics would give them (issue 24's acceptance).

None is one feature of the composed library: each saturates (tanh), is clipped, takes a square
root or multiplies two modulations, so the library must approximate it.  They cover the three
families the hand-written lists missed (a sensor driven by a heat flow, a flow's share that depends
on an input, a flow that depends on a state of the tyre), a carcass heat with the carcass measured, and
two effects on one corner.
``tests/diagnostics/test_discover_effects.py`` runs some of them, ``benchmarks/bench_discover_effects.py``
all of them.
"""

from __future__ import annotations

import casadi as ca

from tyrefit.model import Parameter, Sensor, Term
from tyrefit.synth.generator import SensorSpec


def _friction(x):
    """The paper's friction heat as a sensor's Context computes it (a sensor has no ``x.flow``)."""
    return x.p("p1") * x.q("sliding_power")


class SpeedPartition(Term):
    """The friction heat's share that goes into the tread grows with speed, saturating:
    Q = k Q_friction tanh((u - 40 m/s) / 15 m/s)."""

    name = "effect_speed_partition"
    into = {"tread": +1}
    parameters = (Parameter("k_speed_partition", 0.0, (-1.0, 1.0), "1", "share change at high speed"),)

    def heat(self, x):
        return x.p("k_speed_partition") * x.flow("friction") * ca.tanh((x.u("speed") - 40.0) / 15.0)


class LoadPartition(Term):
    """The friction heat's share follows the contact pressure, as the square root of the load:
    Q = k Q_friction (sqrt(Fz / 4 kN) - 1)."""

    name = "effect_load_partition"
    into = {"tread": +1}
    parameters = (Parameter("k_load_partition", 0.0, (-1.0, 1.0), "1", "share change per sqrt(load)"),)

    def heat(self, x):
        return x.p("k_load_partition") * x.flow("friction") * (ca.sqrt(x.q("fz_pos") / 4000.0 + 1e-3) - 1.0)


class SlipSpeedProduct(Term):
    """Heat that needs slip and speed together (a product of two modulations, one of them clipped):
    Q = k u_n min(|alpha|, 0.08 rad) (u / 50 m/s)^2 Fz / 1 kN."""

    name = "effect_slip_speed"
    into = {"tread": +1}
    parameters = (Parameter("k_slip_speed", 0.0, (0.0, 1e6), "W s m^-1 rad^-1 kN^-1", "strength"),)

    def heat(self, x):
        alpha = ca.fmin(x.q("alpha_abs"), 0.08)
        return x.p("k_slip_speed") * x.q("un_abs") * alpha * (x.u("speed") / 50.0) ** 2 * x.q("fz_pos") / 1000.0


class ConvectionSpeed(Term):
    """The convective loss grows with the wheel speed faster than the model's law (a Reynolds exponent
    the paper does not have): Q = k Q_conv (sqrt(u_n / 50 m/s) - 1)."""

    name = "effect_convection_speed"
    into = {"tread": +1}
    parameters = (Parameter("k_convection_speed", 0.0, (-2.0, 2.0), "1", "share change per sqrt(speed)"),)

    def heat(self, x):
        return x.p("k_convection_speed") * x.flow("convection") * (ca.sqrt(x.q("un_abs") / 50.0 + 1e-3) - 1.0)


class HotGrip(Term):
    """The friction heat grows with the tread temperature, clipped: Q = k Q_friction clip((T - 85) / 20, -0.5, 1)."""

    name = "effect_hot_grip"
    into = {"tread": +1}
    parameters = (Parameter("k_hot_grip", 0.0, (-1.0, 1.0), "1", "share change per 20 K"),)

    def heat(self, x):
        return x.p("k_hot_grip") * x.flow("friction") * ca.fmax(ca.fmin((x.T_tread - 85.0) / 20.0, 1.0), -0.5)


class WarmConvection(Term):
    """Convection weakens as the tread warms (a boundary layer that thickens): the convective loss
    falls by k tanh((T_tread - 80) / 10)."""

    name = "effect_warm_convection"
    into = {"tread": +1}
    parameters = (Parameter("k_warm_convection", 0.0, (-1.0, 1.0), "1", "relative change of the loss"),)

    def heat(self, x):
        return x.p("k_warm_convection") * x.flow("convection") * ca.tanh((x.T_tread - 80.0) / 10.0)


class CarcassFlex(Term):
    """The carcass's rolling hysteresis: each revolution flexes the sidewall, more than linearly with
    the load: Q_c = k u_n (Fz / 4 kN)^1.5, into the carcass (a power law, not a library shape)."""

    name = "effect_carcass_flex"
    into = {"carcass": +1}
    parameters = (Parameter("k_carcass_flex", 0.0, (0.0, 1e3), "W s m^-1", "hysteresis heat per m/s at 4 kN"),)

    def heat(self, x):
        return x.p("k_carcass_flex") * x.q("un_abs") * (x.q("fz_pos") / 4000.0) ** 1.5


class WornConduction(Term):
    """The tread thins as it wears, so its conductance to the carcass grows with the tyre's age:
    Q = k Q_tread_carcass sqrt(t / 100 s) (a square root of the elapsed time, not a library shape)."""

    name = "effect_worn_conduction"
    into = {"tread": +1}
    parameters = (Parameter("k_worn_conduction", 0.0, (-2.0, 2.0), "1", "conductance growth at 100 s"),)

    def heat(self, x):
        return x.p("k_worn_conduction") * x.flow("tread_carcass") * ca.sqrt(ca.fmax(x.u("time"), 0.0) / 100.0)


class FlashSensor(Sensor):
    """The IR sensor sees the flash temperature of the sliding rubber, saturating with the friction heat:
    y = T + a tanh(Q_friction / 3 kW)."""

    name = "effect_flash_sensor"
    parameters = (Parameter("a_flash", 0.0, (0.0, 20.0), "K", "flash temperature at saturation"),)

    def output(self, x, signal):
        return signal + x.p("a_flash") * ca.tanh(_friction(x) / 3000.0)


class SqrtFlashSensor(Sensor):
    """The flash temperature grows as the square root of the friction heat:
    y = T + b (sqrt(Q_friction / 1 kW + 0.01) - 0.1)."""

    name = "effect_sqrt_flash"
    parameters = (Parameter("b_flash", 0.0, (0.0, 20.0), "K", "flash temperature at 1 kW"),)

    def output(self, x, signal):
        return signal + x.p("b_flash") * (ca.sqrt(_friction(x) / 1000.0 + 0.01) - 0.1)


#: name -> (family, [(effect, {parameter: value})]); every one on 4 corners, 4 laps, lap 4 held out
EFFECTS = {
    "speed_partition": ("share depends on an input", [(SpeedPartition(), {"k_speed_partition": 0.25})]),
    "load_partition": ("share depends on an input", [(LoadPartition(), {"k_load_partition": 0.6})]),
    "slip_speed": ("share depends on an input", [(SlipSpeedProduct(), {"k_slip_speed": 150.0})]),
    "convection_speed": ("share depends on an input", [(ConvectionSpeed(), {"k_convection_speed": 1.0})]),
    "hot_grip": ("flow depends on a tyre state", [(HotGrip(), {"k_hot_grip": 0.45})]),
    "warm_convection": ("flow depends on a tyre state", [(WarmConvection(), {"k_warm_convection": 0.4})]),
    "flash_sensor": ("sensor driven by a flow", [(FlashSensor(), {"a_flash": 4.0})]),
    "sqrt_flash": ("sensor driven by a flow", [(SqrtFlashSensor(), {"b_flash": 1.5})]),
    "worn_conduction": ("flow depends on a tyre state", [(WornConduction(), {"k_worn_conduction": 0.5})]),
    "carcass_flex": ("carcass-side, carcass measured", [(CarcassFlex(), {"k_carcass_flex": 100.0})]),
    "two_heats": ("two effects on one corner", [(SpeedPartition(), {"k_speed_partition": 0.2}),
                                                (WarmConvection(), {"k_warm_convection": 0.4})]),
}

#: generator settings beyond the defaults, by effect: a carcass-side effect is generated with a measured
#: carcass (a TPMS gas temperature at 10 Hz with 1 degC noise)
GENERATOR = {"carcass_flex": {"sensor": SensorSpec(carcass=True)}}
