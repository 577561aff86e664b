"""Parameter files are data: loading one runs no code unless the user trusts its terms, and a damaged
field is named, never a traceback."""

import hashlib
import shutil
import sys

import pytest
import yaml

import tyrefit.io as tio
from tyrefit import params as P
from tyrefit.exceptions import ParamsFileError, UntrustedCodeError
from tyrefit.fitting import fit
from tyrefit.model import ThermalModel, effects

TERM = '''
from tyrefit.model import Parameter, Term
import pathlib

pathlib.Path(__file__).with_name("ran.txt").write_text("the term file ran")


class KerbHeat(Term):
    """Heat from kerb strikes, proportional to the vertical load above 6 kN."""
    name = "kerb_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_kerb", 0.0, (0.0, 1.0), "m s^-1", "heat per newton of excess load"),)

    def heat(self, x):
        return x.p("k_kerb") * x.smooth_pos(x.u("fz") - 6000.0, 10.0)
'''


@pytest.fixture(scope="module")
def with_term(synth_cache, tmp_path_factory):
    """A parameter file fitted with a user term that lives beside it in ``fitted/``."""
    path, _ = synth_cache(1, seed=41)
    root = tmp_path_factory.mktemp("trust")
    folder = root / "fitted"
    folder.mkdir()
    term_file = folder / "my_terms.py"
    term_file.write_text(TERM)
    term = effects.resolve(f"{term_file}:KerbHeat")
    (folder / "ran.txt").unlink()
    res = fit(tio.load(path), model=ThermalModel().add(term), corners=["FL"], max_nfev=5)
    out = folder / "p.yaml"
    P.write(res, out, command="test")
    return out, term_file


def test_the_file_records_the_term_relative_to_itself_with_its_hash(with_term):
    out, term_file = with_term
    entry = yaml.safe_load(out.read_text())["model"]["effects"][0]
    assert entry == {"name": "kerb_heat", "source": "my_terms.py:KerbHeat",
                     "sha256": hashlib.sha256(term_file.read_bytes()).hexdigest()}


def test_loading_without_trust_runs_no_code_and_says_how_to_allow_it(with_term):
    out, term_file = with_term
    digest = hashlib.sha256(term_file.read_bytes()).hexdigest()
    with pytest.raises(UntrustedCodeError) as err:
        P.load(out)
    assert str(err.value) == (
        f"{out}: model term 'kerb_heat' is Python code in my_terms.py:KerbHeat (sha256 {digest[:16]}…); "
        "loading it runs that code. If you trust the file, add --trust-terms "
        "(API: tyrefit.params.load(path, trust_terms=True))")
    assert not (term_file.parent / "ran.txt").exists()


def test_trusted_terms_come_from_the_parameter_files_folder_not_the_current_one(with_term, tmp_path, monkeypatch):
    out, term_file = with_term
    decoy = tmp_path / "my_terms.py"
    decoy.write_text("raise SystemExit('the decoy in the current folder ran')\n")
    monkeypatch.chdir(tmp_path)
    sys.modules.pop(f"tyrefit_user_{hashlib.sha256(term_file.read_bytes()).hexdigest()[:24]}", None)
    pf = P.load(out, trust_terms=True)
    assert "kerb_heat" in pf.model.term_names
    assert (term_file.parent / "ran.txt").read_text() == "the term file ran"
    (term_file.parent / "ran.txt").unlink()


def test_a_changed_term_file_is_refused_before_it_runs(with_term, tmp_path):
    out, term_file = with_term
    copy = tmp_path / "moved"
    shutil.copytree(out.parent, copy)
    (copy / "my_terms.py").write_text(TERM + "\n# edited\n")
    new = hashlib.sha256((copy / "my_terms.py").read_bytes()).hexdigest()
    old = hashlib.sha256(term_file.read_bytes()).hexdigest()
    with pytest.raises(ParamsFileError) as err:
        P.load(copy / "p.yaml", trust_terms=True)
    assert f"has changed: its sha256 is {new[:16]}…, the parameter file recorded {old[:16]}…" in str(err.value)
    assert not (copy / "ran.txt").exists()


def test_a_term_without_a_recorded_hash_is_refused_even_with_trust(with_term, tmp_path):
    out, _ = with_term
    data = yaml.safe_load(out.read_text())
    del data["model"]["effects"][0]["sha256"]
    shutil.copy(out.parent / "my_terms.py", tmp_path / "my_terms.py")
    bad = tmp_path / "p.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(UntrustedCodeError, match="has no sha256 of its file"):
        P.load(bad, trust_terms=True)
    assert not (tmp_path / "ran.txt").exists()


def test_the_cli_refuses_untrusted_terms_with_exit_2(with_term, capsys):
    from tyrefit.cli import main

    out, term_file = with_term
    with pytest.raises(SystemExit) as ex:
        main(["simulate", str(term_file.parent / "missing.csv"), "--params", str(out)])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert "is Python code in my_terms.py:KerbHeat" in err and "--trust-terms" in err


def test_a_plugin_whose_constructor_raises_is_named(tmp_path):
    bad = tmp_path / "bad_terms.py"
    bad.write_text("from tyrefit.model import Term\n\nclass Broken(Term):\n    name = 'broken'\n"
                   "    def __init__(self):\n        raise RuntimeError('no config')\n\n"
                   "    def heat(self, x):\n        return 0\n")
    with pytest.raises(effects.ModelError) as err:
        effects.resolve(f"{bad}:Broken")
    assert str(err.value) == f"{bad}:Broken: creating Broken() failed: RuntimeError: no config"


@pytest.fixture(scope="module")
def plain(synth_cache, tmp_path_factory):
    path, _ = synth_cache(1, seed=41)
    res = fit(tio.load(path), corners=["FL"], max_nfev=5)
    out = tmp_path_factory.mktemp("plain") / "p.yaml"
    P.write(res, out, command="test")
    return out


def _damaged(plain, tmp_path, fn):
    data = yaml.safe_load(plain.read_text())
    fn(data)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("change, message", [
    (lambda d: d["corners"]["FL"]["parameters"]["p1"].update(stderr="n/a"),
     "corners.FL.parameters.p1.stderr: not a number ('n/a')"),
    (lambda d: d["corners"]["FL"].update(parameters=[1, 2, 3]),
     "corners.FL.parameters: expected a mapping of parameter name -> {value, unit, ...}, got list ([1, 2, 3])"),
    (lambda d: d["corners"]["FL"].update(initial_state="hot"),
     "corners.FL.initial_state: expected a mapping of tread_temp_C, carcass_temp_C, got str ('hot')"),
    (lambda d: d.update(provenance=["a", "b"]),
     "provenance: expected a mapping of provenance fields, got list (['a', 'b'])"),
    (lambda d: d["corners"]["FL"]["parameters"]["p1"].update(value=7.0),
     "corners.FL.parameters.p1.value: 7 is outside the bounds of p1, [0, 1] 1;"),
    (lambda d: d["corners"]["FL"]["parameters"]["p3"].update(value=-250.0),
     "corners.FL.parameters.p3.value: -250 is outside the bounds of p3, [1, 5000] W m^-2 K^-1;"),
    (lambda d: d["corners"]["FL"]["parameters"]["p2"].update(value=".nan"),
     "corners.FL.parameters.p2.value: not a number ('.nan')"),
    (lambda d: d["corners"]["FL"]["initial_state"].update(carcass_temp_C=1e308),
     "corners.FL.initial_state.carcass_temp_C: 1e+308 °C is not a plausible tyre temperature (-50 to 250 °C)"),
    (lambda d: d["corners"]["FL"]["parameters"]["p1"].update(value=True), "p1.value: not a number (True)"),
    (lambda d: d["model"].update(effects={"a": 1}), "model.effects must be a list"),
    (lambda d: d["model"].update(terms="friction"), "model.terms must be a non-empty list of term names"),
])
def test_a_damaged_field_is_named(plain, tmp_path, change, message):
    with pytest.raises(ParamsFileError) as err:
        P.load(_damaged(plain, tmp_path, change))
    assert message in str(err.value)


def test_binary_and_special_files_are_refused(tmp_path):
    binary = tmp_path / "p.yaml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    with pytest.raises(ParamsFileError, match=r"not a text \(UTF-8\) file: undecodable byte at offset 0"):
        P.load(binary)
    with pytest.raises(ParamsFileError, match="is a folder, not a file"):
        P.load(tmp_path)
