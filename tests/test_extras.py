"""tyrefit.extras.require: the module when installed, else one message naming the extra."""

import sys

import pytest

from tyrefit.exceptions import MissingExtraError
from tyrefit.extras import require


def test_an_installed_module_is_returned():
    import json

    assert require("export", "json") is json


def test_a_hidden_module_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "fmpy", None)  # import fmpy now raises ImportError
    with pytest.raises(MissingExtraError) as info:
        require("export", "fmpy")
    assert str(info.value) == ("exporting the fitted model (FMU validation with FMPy) needs the optional package "
                               "'fmpy', which is not installed; install it with: pip install 'tyrefit[export]'")


def test_an_unknown_extra_is_a_programming_error():
    with pytest.raises(ValueError, match="unknown extra 'nope'"):
        require("nope", "json")
