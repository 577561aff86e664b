"""Effects outside every library of discovery, written as physics would give them (issue 24's acceptance).

None is one feature of the composed library: each saturates (tanh), is clipped, takes a square
root or multiplies two modulations, so the library must approximate it.  They cover the three
families the hand-written lists missed (a sensor driven by a heat flow, a flow's share that depends
on an input, a flow that depends on a state of the tyre) and two effects on one corner.
``tests/diagnostics/test_discover_effects.py`` runs some of them, ``benchmarks/bench_discover_effects.py``
all of them.
"""

from __future__ import annotations

import casadi as ca

from tyrefit.model import Parameter, Sensor, Term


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
    "hot_grip": ("flow depends on a tyre state", [(HotGrip(), {"k_hot_grip": 0.45})]),
    "warm_convection": ("flow depends on a tyre state", [(WarmConvection(), {"k_warm_convection": 0.4})]),
    "flash_sensor": ("sensor driven by a flow", [(FlashSensor(), {"a_flash": 4.0})]),
    "sqrt_flash": ("sensor driven by a flow", [(SqrtFlashSensor(), {"b_flash": 1.5})]),
    "two_heats": ("two effects on one corner", [(SpeedPartition(), {"k_speed_partition": 0.2}),
                                                (WarmConvection(), {"k_warm_convection": 0.4})]),
}
