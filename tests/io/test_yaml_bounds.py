"""Every YAML file tyrefit reads is bounded: an alias bomb ("billion laughs"), a document nested too deep,
too large or holding too many values is refused with one message that names the file, before anything
is built; a file with a few aliases still loads."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tyrefit import params as P
from tyrefit.cli import main
from tyrefit.exceptions import ChannelMapError, ParamsFileError, TyrefitError
from tyrefit.io.channel_map import load_channel_map
from tyrefit.yamlfile import MAX_ALIAS_NODES, MAX_DEPTH, MAX_NODES, parse_yaml, short
from tyrefit.race.grip import CompoundError, load_compound
from tyrefit.vehicle import sample_car_path

REPO = Path(__file__).resolve().parents[2]
BOMB = f"stand for more than {MAX_ALIAS_NODES} values (an alias bomb?); tyrefit's data files need no aliases"


def laughs(levels: int = 9) -> str:
    """Anchors a0..a{levels-1}, each a list of ten aliases of the one before: the last stands for 10^levels values."""
    lines = ['a0: &a0 "lol"']
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


def _bomb_in(text: str, key: str, levels: int = 9) -> str:
    """``text`` (a YAML file) with the anchors first and the top-level (or indented) ``key``'s value
    replaced by the largest alias."""
    pattern = re.compile(rf"^(\s*{re.escape(key)}:)[^\n]*$", re.M)
    assert pattern.search(text), key
    return "_laughs:\n" + "".join("  " + ln + "\n" for ln in laughs(levels).splitlines()) + \
        pattern.sub(rf"\1 *a{levels - 1}", text, count=1)


def _cli(args: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as ex:
        main(args)
    err = " ".join(capsys.readouterr().err.split())
    assert ex.value.code == 2 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("key", ["mass", "front"])
def test_a_car_file_alias_bomb_is_refused_through_fit(tmp_path, key, capsys):
    car = tmp_path / "car.yaml"
    car.write_text(_bomb_in(sample_car_path().read_text(), key))
    err = _cli(["fit", str(REPO / "telemetry" / "lap.csv"), "--car", str(car), "-o", str(tmp_path / "p.yaml")],
               capsys)
    assert f"error: {car}: the YAML's aliases (*name) {BOMB}" in err
    assert not (tmp_path / "p.yaml").exists()


def test_a_parameter_file_alias_bomb_in_model_version_is_refused(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(_bomb_in(_params_text(), "version"))
    err = _cli(["simulate", str(REPO / "telemetry" / "lap.csv"), "--params", str(p)], capsys)
    assert f"error: {p}: the YAML's aliases (*name) {BOMB}" in err


def _params_text() -> str:
    return ("schema: {name: tyrefit.params, version: 1}\nmodel:\n  name: tread-carcass\n  version: '2'\n"
            "  terms: [friction, convection, track_conduction, tread_carcass, deflection]\ncorners: {}\n"
            "provenance: {}\n")


def test_a_channel_map_alias_bomb_is_refused(tmp_path, capsys):
    m = tmp_path / "m.yaml"
    m.write_text(_bomb_in("channels:\n  speed: {column: speed, unit: m/s}\n", "speed"))
    with pytest.raises(ChannelMapError) as err:
        load_channel_map(m)
    assert str(err.value) == f"channel map {str(m)!r}: the YAML's aliases (*name) {BOMB}: write the values out"
    assert BOMB in _cli(["inspect", str(REPO / "telemetry" / "lap.csv"), "--map", str(m)], capsys)


def test_a_compound_alias_bomb_is_refused(tmp_path):
    c = tmp_path / "c.yaml"
    c.write_text(_bomb_in("name: x\ngrip: {window_C: [80, 95]}\nwear: {w_p1: 0.05}\n", "name"))
    with pytest.raises(CompoundError) as err:
        load_compound(c)
    assert str(err.value) == f"{c}: the YAML's aliases (*name) {BOMB}: write the values out"


def test_a_few_aliases_still_load():
    data = parse_yaml(laughs(4), "f")  # a3 stands for 1000 values
    assert len(data["a3"]) == 10 and data["a3"][0][0] == ["lol"] * 10


@pytest.mark.parametrize("text, message", [
    ("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), f"f: the YAML nests mappings and lists more than {MAX_DEPTH} "
     "deep; tyrefit's data files nest a few levels deep; is it the right file?"),
    ("[" + "0," * MAX_NODES + "0]", f"f: the YAML holds more than {MAX_NODES} values (aliases expanded); "
     "tyrefit's data files hold a few thousand; is it the right file?"),
    ("a: &a [1, *a]\n", "f: the YAML's alias *a is inside the value it names (a loop); tyrefit's data files need "
     "no aliases: write the values out"),
    ("x: " + "y" * (1024 * 1024), "f: 1.0 MiB of YAML; files of more than 1 MiB are refused (tyrefit's data files "
     "are a few kB)"),
])
def test_deep_large_and_looping_documents_are_refused(text, message):
    with pytest.raises(TyrefitError) as err:
        parse_yaml(text, "f")
    assert str(err.value) == message


def test_a_deep_parameter_file_is_refused_by_name(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("model: " + "{a: " * 100 + "1" + "}" * 100 + "\n")
    with pytest.raises(ParamsFileError, match=f"^{re.escape(str(p))}: the YAML nests mappings and lists more than"):
        P.load(p)


def test_short_never_reprs_a_large_value_whole():
    shared: list = ["lol"] * 10
    for _ in range(8):
        shared = [shared] * 10  # 10^9 leaves, shared: repr() would never end
    text = short(shared)
    assert len(text) <= 40 and text.startswith("[[[")
