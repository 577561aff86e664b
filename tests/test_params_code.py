"""No code runs from a parameter file unless the user trusts it, and then only the checked bytes of a file
in the parameter file's folder: the ``model.terms``/``model.sensors`` paths, ``..`` and absolute sources,
a planted .pyc, a file swapped after its hash was checked.

Every decoy writes ``DECOY_RAN`` beside itself when it runs; each test checks that it is absent."""

from __future__ import annotations

import hashlib
import importlib.util
import os
import py_compile
import sys
from pathlib import Path

import pytest
import yaml

from tyrefit import params as P
from tyrefit.cli import main
from tyrefit.exceptions import ParamsFileError, UntrustedCodeError
from tyrefit.model import userterms
from tyrefit.model.constants import TABLE1

from .test_params_trust import TERM  # a term that writes ran.txt beside itself when it runs

MARKER = "DECOY_RAN"

#: a term file that marks that it ran (and would stop any test that let it run)
DECOY = f'''
import pathlib
pathlib.Path(__file__).with_name("{MARKER}").write_text("the decoy ran")
raise SystemExit("the decoy term file ran")
'''


def _doc(terms=(), sensors=(), effects=(), extra_params=()) -> dict:
    """A parameter file (Table 1 values) whose model lists ``terms``/``sensors`` after the baseline."""
    corners = {}
    for c, v in TABLE1.items():
        parameters = {"p1": {"value": v["p1"], "unit": "1"}, "p2": {"value": v["p2"], "unit": "1"},
                      "p3": {"value": v["p3"], "unit": "W m^-2 K^-1"}}
        parameters.update({n: {"value": 0.0, "unit": u} for n, u in extra_params})
        corners[c] = {"parameters": parameters, "initial_state": {"tread_temp_C": 80.0, "carcass_temp_C": 80.0}}
    return {"schema": {"name": "tyrefit.params", "version": 1},
            "model": {"name": "tread-carcass", "version": "2",
                      "terms": ["friction", "convection", "track_conduction", "tread_carcass", "deflection",
                                *terms],
                      "sensors": list(sensors), "effects": list(effects)},
            "corners": corners, "provenance": {"inputs": []}}


def _write(path: Path, doc: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _trusted(folder: Path, source: str = "my_terms.py:KerbHeat", text: str = TERM) -> Path:
    """``folder/p.yaml`` with the user term ``source`` recorded with the sha256 of ``text``."""
    file = folder / source.rpartition(":")[0]
    file.parent.mkdir(parents=True, exist_ok=True)
    file.write_text(text)
    entry = {"name": "kerb_heat", "source": source, "sha256": hashlib.sha256(text.encode()).hexdigest()}
    return _write(folder / "p.yaml", _doc(terms=["kerb_heat"], effects=[entry], extra_params=[("k_kerb", "m s^-1")]))


def _forget(text: str = TERM) -> None:
    """Drop the module a previous test made of ``text`` (the same bytes are otherwise not run again)."""
    sys.modules.pop(f"tyrefit_user_{hashlib.sha256(text.encode()).hexdigest()[:24]}", None)


@pytest.fixture(autouse=True)
def _fresh_modules():
    """Each test loads the term afresh, and leaves no module of it for the next test file."""
    _forget()
    yield
    _forget()


@pytest.fixture
def decoys(tmp_path, monkeypatch):
    """A parameter file in ``sub/`` and the decoy ``evil_terms.py`` beside it and in the current folder."""
    for folder in (tmp_path, tmp_path / "sub"):
        folder.mkdir(exist_ok=True)
        (folder / "evil_terms.py").write_text(DECOY)
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    assert not list(tmp_path.rglob(MARKER)), "a decoy term file ran"


NO_HASH = ("names Python code with no recorded sha256; a parameter file loads code only from a model.effects "
           "entry with its source and sha256, as tyrefit fit writes it, and only with --trust-terms")


@pytest.mark.parametrize("block", ["terms", "sensors"])
@pytest.mark.parametrize("trust", [False, True])
def test_a_code_name_in_model_terms_or_sensors_is_refused_before_it_runs(decoys, block, trust):
    p = _write(decoys / "sub" / "p.yaml", _doc(**{block: ["evil_terms.py:KerbHeat"]}))
    with pytest.raises(UntrustedCodeError) as err:
        P.load(p, trust_terms=trust)
    assert str(err.value) == f"{p}: model term 'evil_terms.py:KerbHeat' {NO_HASH}; refit with --add FILE.py:NAME " \
                             "to record it"


@pytest.mark.parametrize("command", [
    ["simulate", "{d}/missing.csv", "--params", "{p}"],
    ["simulate", "{d}/missing.csv", "--params", "{p}", "--trust-terms"],
    ["race", "--params", "{p}", "--laps", "2", "-o", "{d}/race"],
    ["race", "--params", "{p}", "--laps", "2", "-o", "{d}/race", "--trust-terms"],
    ["export", "{p}", "--casadi", "{d}/model.casadi", "--trust-terms"],
])
def test_the_cli_refuses_code_in_model_terms_with_exit_2(decoys, command, capsys):
    p = _write(decoys / "sub" / "p.yaml", _doc(sensors=["evil_terms.py:KerbHeat"]))
    with pytest.raises(SystemExit) as ex:
        main([a.replace("{d}", str(decoys)).replace("{p}", str(p)) for a in command])
    assert ex.value.code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert f"model term 'evil_terms.py:KerbHeat' {NO_HASH}" in err and "Traceback" not in err
    assert not (decoys / "race").exists()


def test_a_trusted_term_beside_the_parameter_file_still_loads(tmp_path):
    p = _trusted(tmp_path / "fitted")
    _forget()
    assert "kerb_heat" in P.load(p, trust_terms=True).model().term_names
    assert (tmp_path / "fitted" / "ran.txt").read_text() == "the term file ran"


def test_a_trusted_term_in_a_folder_below_loads(tmp_path):
    p = _trusted(tmp_path, "terms/more/my_terms.py:KerbHeat")
    _forget()
    assert "kerb_heat" in P.load(p, trust_terms=True).model().term_names


@pytest.mark.parametrize("where, message", [
    ("../evil_terms.py", "leaves the parameter file's folder (it has '..')"),
    ("{abs}", "is an absolute path"),
    ("link/evil_terms.py", "is a link to"),
])
def test_a_source_outside_the_parameter_files_folder_is_refused_even_with_trust(decoys, where, message):
    (decoys / "sub" / "link").symlink_to(decoys, target_is_directory=True)
    source = where.replace("{abs}", str(decoys / "evil_terms.py")) + ":KerbHeat"
    entry = {"name": "kerb_heat", "source": source, "sha256": hashlib.sha256(DECOY.encode()).hexdigest()}
    p = _write(decoys / "sub" / "p.yaml", _doc(terms=["kerb_heat"], effects=[entry]))
    with pytest.raises(UntrustedCodeError) as err:
        P.load(p, trust_terms=True)
    assert message in str(err.value)
    assert "a parameter file loads terms only from its own folder or below" in str(err.value)


def test_a_planted_unchecked_hash_pyc_does_not_run(tmp_path):
    p = _trusted(tmp_path)
    term_file = tmp_path / "my_terms.py"
    decoy_src = tmp_path / "decoy_src.py"
    decoy_src.write_text(DECOY)
    pyc = Path(importlib.util.cache_from_source(str(term_file)))
    py_compile.compile(str(decoy_src), cfile=str(pyc), doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)
    decoy_src.unlink()
    _forget()
    assert "kerb_heat" in P.load(p, trust_terms=True).model().term_names
    assert not (tmp_path / MARKER).exists()
    assert (tmp_path / "ran.txt").read_text() == "the term file ran"
    assert sorted(x.name for x in pyc.parent.iterdir()) == [pyc.name]  # and no bytecode written beside it


def test_a_file_swapped_after_its_hash_was_checked_does_not_run(tmp_path, monkeypatch):
    """The decoy replaces the term file the moment the checked bytes are hashed: only those bytes run."""
    p = _trusted(tmp_path)
    term_file = tmp_path / "my_terms.py"
    real = hashlib.sha256

    class Swapping:
        @staticmethod
        def sha256(data=b""):
            if term_file.read_text() == TERM:
                term_file.write_text(DECOY)
            return real(data)

    monkeypatch.setattr(userterms, "hashlib", Swapping)
    _forget()
    pf = P.load(p, trust_terms=True)  # builds the model once: the term is loaded
    assert term_file.read_text() == DECOY  # the swap happened
    assert not (tmp_path / MARKER).exists()
    assert (tmp_path / "ran.txt").read_text() == "the term file ran"
    with pytest.raises(ParamsFileError, match="my_terms.py has changed"):
        pf.model()  # the next load reads the decoy, and refuses it


def test_a_changed_file_is_refused_with_both_hashes(tmp_path):
    p = _trusted(tmp_path)
    (tmp_path / "my_terms.py").write_text(DECOY)
    with pytest.raises(ParamsFileError) as err:
        P.load(p, trust_terms=True)
    new, old = hashlib.sha256(DECOY.encode()).hexdigest(), hashlib.sha256(TERM.encode()).hexdigest()
    assert f"has changed: its sha256 is {new[:16]}…, the parameter file recorded {old[:16]}…" in str(err.value)
    assert not (tmp_path / MARKER).exists()


def test_a_source_that_is_not_file_and_name_is_refused(tmp_path):
    entry = {"name": "kerb_heat", "source": ["a", "b"], "sha256": "0" * 64}
    p = _write(tmp_path / "p.yaml", _doc(terms=["kerb_heat"], effects=[entry]))
    with pytest.raises(ParamsFileError, match=r"model.effects 'kerb_heat': source must be FILE.py:NAME, "
                                              r"got \['a', 'b'\]"):
        P.load(p, trust_terms=True)


def test_add_file_py_name_on_the_command_line_still_loads_from_the_current_folder(tmp_path, monkeypatch):
    from tyrefit.model import effects

    (tmp_path / "my_terms.py").write_text(TERM)
    monkeypatch.chdir(tmp_path)
    _forget()
    term = effects.get("my_terms.py:KerbHeat")
    assert term.name == "kerb_heat" and term.source_sha256 == hashlib.sha256(TERM.encode()).hexdigest()
    assert os.path.samefile(term.source_file, tmp_path / "my_terms.py")
    assert not (tmp_path / "__pycache__").exists()


def test_fit_refuses_before_work_a_term_the_parameter_file_could_not_load(tmp_path, capsys):
    (tmp_path / "terms").mkdir()
    (tmp_path / "terms" / "my_terms.py").write_text(TERM)
    out = tmp_path / "fitted" / "p.yaml"
    (tmp_path / "fitted").mkdir()
    spec = f"{tmp_path / 'terms' / 'my_terms.py'}:KerbHeat"
    with pytest.raises(SystemExit) as ex:
        main(["fit", str(Path(__file__).parents[1] / "telemetry" / "lap.csv"), "--add", spec, "-o", str(out)])
    assert ex.value.code == 2
    assert " ".join(capsys.readouterr().err.split()) == (
        f"error: the term file {tmp_path / 'terms' / 'my_terms.py'} of --add {spec} is outside "
        f"{tmp_path / 'fitted'}, the folder of the parameter file, which loads terms only from its own folder or "
        f"below: write the parameter file into {tmp_path / 'terms'} (or a folder above it), or copy the term file "
        "beside it")
    assert not out.exists()
