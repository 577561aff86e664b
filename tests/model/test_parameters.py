"""Parameters keeps the Mapping contract: name -> Parameter for keys, values and items alike."""

from collections.abc import Mapping, ValuesView

from tyrefit.model import ThermalModel
from tyrefit.model.constants import TABLE1


def test_parameters_is_a_mapping_of_parameter_objects():
    params = ThermalModel().build().default_parameters("FL")
    assert isinstance(params, Mapping)
    assert isinstance(params.values(), ValuesView)
    assert [p.name for p in params.values()] == list(params) == ["p1", "p2", "p3"]
    assert dict(params.items())["p3"] is params["p3"]
    assert params.valuesdict() == {"p1": TABLE1["FL"]["p1"], "p2": TABLE1["FL"]["p2"], "p3": TABLE1["FL"]["p3"]}
    assert list(params.vector()) == [TABLE1["FL"][n] for n in ("p1", "p2", "p3")]
