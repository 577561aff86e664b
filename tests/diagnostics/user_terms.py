"""A user-defined term that is not in the library (used by the diagnostics tests)."""

from tyrefit.model import Parameter, Term


class BrakeDuctHeat(Term):
    """Hot brake-duct air blown onto the tread while braking: Q = k_duct * brake power."""

    name = "brake_duct_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_duct", 0.0, (0.0, 0.1), "1", "share of the brake power blown onto the tread"),)

    def heat(self, x):
        return x.p("k_duct") * x.q("brake_power")
