"""Fuzzing the parameter loader: mutated parameter files raise a TyrefitError or load, quickly.

The mutations start from a real parameter file (written by ``tyrefit fit``) and damage it as text
(bytes flipped, spans cut or repeated) and as data (a field replaced by a value of another type).
"""

from __future__ import annotations

import warnings

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tyrefit.io as tio
from tyrefit import params as P
from tyrefit.exceptions import TyrefitError, TyrefitWarning
from tyrefit.fitting import fit

FUZZ = settings(max_examples=120, deadline=5000, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module")
def original(synth_cache, tmp_path_factory):
    path, _ = synth_cache(1, seed=51)
    out = tmp_path_factory.mktemp("fuzz_params") / "p.yaml"
    P.write(fit(tio.load(path), corners=["FL", "RR"], max_nfev=5), out, command="test")
    return out.read_bytes()


def _load(data: bytes, tmp_path) -> None:
    target = tmp_path / "fuzzed.yaml"
    target.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TyrefitWarning)
        try:
            pf = P.load(target)
        except TyrefitError:
            return
        for c in pf.corners:
            pf.parameters(c)
            pf.corners[c].initial_states[0]


@FUZZ
@given(data=st.data())
def test_mutated_bytes(original, tmp_path, data):
    raw = bytearray(original)
    for _ in range(data.draw(st.integers(1, 6))):
        kind = data.draw(st.sampled_from(["flip", "cut", "repeat", "insert"]))
        i = data.draw(st.integers(0, len(raw) - 1))
        j = min(len(raw), i + data.draw(st.integers(1, 200)))
        if kind == "flip":
            raw[i] ^= data.draw(st.integers(1, 255))
        elif kind == "cut":
            del raw[i:j]
        elif kind == "repeat":
            raw[i:i] = raw[i:j]
        else:
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=40))
        if not raw:
            raw = bytearray(b"\n")
    _load(bytes(raw), tmp_path)


VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
                   st.text(max_size=10), st.lists(st.integers(), max_size=3),
                   st.dictionaries(st.text(max_size=5), st.integers(), max_size=3))


def _paths(doc, prefix=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


@FUZZ
@given(data=st.data())
def test_a_field_of_another_type(original, tmp_path, data):
    doc = yaml.safe_load(original)
    paths = list(_paths(doc))
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        node = doc
        try:
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = data.draw(VALUES)
        except (KeyError, IndexError, TypeError):
            continue
    _load(yaml.safe_dump(doc).encode(), tmp_path)
