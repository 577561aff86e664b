"""A game is one module in tyrefit/io/games: its Game registration alone makes `tyrefit import`,
`tyrefit inspect` and `tyrefit fit` read its captures.

The toy game's module is written by the test into a folder that is added to the
``tyrefit.io.games`` package's path, which is what dropping the file into tyrefit/io/games does
for the discovery (pkgutil over the package): no other file names the game.
"""

import json
import sys
import textwrap

import numpy as np
import pytest
import yaml

import tyrefit.io as tio
import tyrefit.io.games as games_pkg
from tests.support.cli import run
from tyrefit.io.games import Game, game, games, unregister_game
from tyrefit.io.readers import Reader, readers

#: the whole of the toy game: a magic line, then a numpy .npz of canonical channels and "time"
TOY_MODULE = textwrap.dedent('''
    """A toy logger: b"TOYDUMP1\\\\n" and then an .npz archive of canonical channels (canonical units)."""

    import io

    import numpy as np

    from ..raw import RawRecording
    from ..readers import Reader
    from . import Game, register_game
    from .common import add_channel

    MAGIC = b"TOYDUMP1\\n"


    def is_dump(path, head):
        return head.startswith(MAGIC)


    def read_dump(path, cmap, diag):
        arrays = np.load(io.BytesIO(path.read_bytes()[len(MAGIC):]))
        rec = RawRecording(source=str(path), format="toy-dump")
        for name in arrays.files:
            if name != "time":
                add_channel(rec, name, arrays["time"], arrays[name], None, f"toy {name}")
        rec.provenance["source"] = "toy logger dump"
        return rec


    register_game(Game("toy", "a toy logger's dump", (Reader("toy-dump", "toy logger dump", is_dump, read_dump,
                                                             priority=120),),
                       "export one from the toy logger's menu"))
''')


@pytest.fixture
def toy_game(tmp_path, monkeypatch):
    """The toy game's module dropped beside the built-in game modules (the package's path gets its folder)."""
    folder = tmp_path / "more_games"
    folder.mkdir()
    (folder / "toy.py").write_text(TOY_MODULE)
    monkeypatch.setattr(games_pkg, "__path__", [*games_pkg.__path__, str(folder)])
    yield folder
    unregister_game("toy")
    sys.modules.pop("tyrefit.io.games.toy", None)


def _toy_dump(tel, path):
    """The channels of a loaded recording, as its grid holds them, in the toy's dump."""
    import io

    buf = io.BytesIO()
    np.savez(buf, time=tel.time, **{c: tel.data[c].to_numpy(dtype=float) for c in tel.data.columns})
    path.write_bytes(b"TOYDUMP1\n" + buf.getvalue())
    return path


def test_the_built_in_games_register_themselves():
    assert [g.name for g in games()] == ["f1", "forza", "iracing"]
    assert [r.name for r in game("forza").readers] == ["forza-udp", "forza-csv"]
    assert (game("f1").port, game("forza").port, game("iracing").port) == (20777, 5300, None)
    assert {"f1-udp", "forza-udp", "forza-csv", "iracing-ibt"} <= {r.name for r in readers()}


def test_a_game_records_only_with_a_capture_format_and_a_port():
    reader = Reader("x", "x", lambda p, h: False, lambda p, c, d: None)
    with pytest.raises(TypeError, match="needs both a capture format and a port"):
        Game("x", "x", (reader,), "x", port=1234)
    with pytest.raises(TypeError, match="non-empty tuple of Reader"):
        Game("x", "x", (), "x")


def test_a_new_game_module_is_found_by_import_inspect_and_fit(toy_game, synth_cache, tmp_path, capsys):
    assert [g.name for g in games()] == ["f1", "forza", "iracing", "toy"]
    path, _ = synth_cache(1, seed=21)
    tel = tio.load(path)
    dump = _toy_dump(tel, tmp_path / "run.dump")

    # import: the dump becomes canonical MCAP, the game named as the importer
    out = tmp_path / "run.mcap"
    code, stdout, err = run(["import", "toy", str(dump), "-o", str(out)], capsys)
    assert code == 0, err
    imported = tio.load(out)
    assert imported.meta.provenance["importer"] == "toy"
    assert imported.meta.provenance["source"] == "toy logger dump"
    assert np.allclose(imported.time, tel.time)
    assert np.allclose(imported.channel("speed"), tel.channel("speed"))
    assert np.array_equal(imported.mask("tread_temp", "FL"), tel.mask("tread_temp", "FL"))

    # import refuses another game's file with the toy's own words
    code, _, err = run(["import", "toy", str(path), "-o", str(tmp_path / "no.mcap")], capsys)
    assert code == 2 and "not a toy capture (toy logger dump); export one from the toy logger's menu" in err

    # inspect: recognised by the toy reader from the content
    code, stdout, err = run(["inspect", str(dump), "--json"], capsys)
    assert code == 0, err
    report = json.loads(stdout)
    assert report["format"] == "toy-dump"
    assert report["laps"] and len(report["laps"]) == 1

    # fit: the dump fits to the same parameters as the same frame written as canonical MCAP
    fits = {}
    for name, src in (("dump", dump), ("mcap", path)):
        code, _, err = run(["fit", str(src), "--corners", "FL", "-o", str(tmp_path / f"{name}.yaml")], capsys)
        assert code == 0, err
        fits[name] = yaml.safe_load((tmp_path / f"{name}.yaml").read_text())["corners"]["FL"]["parameters"]
    for p in ("p1", "p2", "p3"):
        assert fits["dump"][p]["value"] == pytest.approx(fits["mcap"][p]["value"], rel=1e-3), p


def test_without_its_module_the_toy_dump_is_not_read(tmp_path, synth_cache, capsys):
    path, _ = synth_cache(1, seed=21)
    dump = _toy_dump(tio.load(path), tmp_path / "run.dump")
    assert game("toy") is None
    code, _, err = run(["import", "toy", str(dump), "-o", str(tmp_path / "x.mcap")], capsys)
    assert code == 2 and "unknown capture kind 'toy'; tyrefit imports: f1, forza, iracing" in err
    code, _, err = run(["inspect", str(dump)], capsys)
    assert code == 2
