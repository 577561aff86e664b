"""tyrefit export: what --help lists, what it writes, and each bad input in one line with exit code 2."""

from __future__ import annotations

import shutil

import pytest

from tests.support.cli import one_line, run


def test_help_lists_the_four_exports(capsys):
    code, out, _ = run(["export", "--help"], capsys)
    assert code == 0
    for option in ("--fmu", "--fmi", "--c", "--casadi", "--corner", "--trust-terms"):
        assert option in out


def test_one_corner_to_every_format(tmp_path, fitted, capsys):
    code, out, err = run(["export", fitted["base"], "--corner", "RL", "--fmu", tmp_path / "rl.fmu", "--c",
                          tmp_path / "c", "--casadi", tmp_path / "rl.casadi"], capsys)
    assert code == 0, err
    assert "FMI 3.0 Model Exchange FMU written to" in out and "C code written to" in out
    from fmpy import read_model_description

    names = {v.name for v in read_model_description(str(tmp_path / "rl.fmu")).modelVariables}
    assert "RL.p1" in names and not any(n.startswith("FL.") for n in names)
    header = (tmp_path / "c" / "tyre.h").read_text()
    assert "TYRE_P_RL" in header and "TYRE_P_FL" not in header
    assert (tmp_path / "rl.casadi").stat().st_size > 1000 and (tmp_path / "rl.casadi.json").exists()


def test_unknown_corner(tmp_path, fitted, capsys):
    code, _, err = run(["export", fitted["base"], "--corner", "XX", "--casadi", tmp_path / "x.casadi"], capsys)
    assert code == 2 and "--corner 'XX': unknown corner; use one of FL, FR, RL, RR" in one_line(err)
    assert not (tmp_path / "x.casadi").exists()


def test_a_corner_the_file_lacks(tmp_path, fitted, capsys):
    import yaml

    data = yaml.safe_load(fitted["base"].read_text())
    del data["corners"]["RR"]
    partial = tmp_path / "front_and_rl.yaml"
    partial.write_text(yaml.safe_dump(data))
    code, _, err = run(["export", partial, "--corner", "RR", "--casadi", tmp_path / "x.casadi"], capsys)
    assert code == 2 and "has no parameters for RR; it has FL, FR, RL" in one_line(err)


def test_a_file_that_does_not_load(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema: {name: tyrefit.params, version: 1}\nmodel: [\n")
    code, _, err = run(["export", bad, "--casadi", tmp_path / "x.casadi"], capsys)
    assert code == 2 and "bad.yaml" in one_line(err) and "YAML" in err
    code, _, err = run(["export", tmp_path / "missing.yaml", "--casadi", tmp_path / "x.casadi"], capsys)
    assert code == 2 and "missing.yaml" in one_line(err)


def test_a_user_term_without_trust_terms(tmp_path, fitted, capsys):
    code, _, err = run(["export", fitted["user"], "--fmu", tmp_path / "u.fmu"], capsys)
    line = one_line(err)
    assert code == 2 and "brake_duct_heat" in line and "--trust-terms" in line
    assert not (tmp_path / "u.fmu").exists()


@pytest.mark.parametrize("option", ["--fmu", "--casadi"])
def test_an_output_over_an_input(tmp_path, fitted, capsys, option):
    copy = tmp_path / "params.yaml"
    shutil.copy(fitted["base"], copy)
    before = copy.read_bytes()
    code, _, err = run(["export", copy, option, copy], capsys)
    assert code == 2 and "tyrefit never writes over an input" in one_line(err)
    assert copy.read_bytes() == before


def test_nothing_to_export(fitted, capsys):
    code, _, err = run(["export", fitted["base"]], capsys)
    assert code == 2 and "nothing to export: give --fmu FILE, --c DIR and/or --casadi FILE" in one_line(err)


def test_no_c_compiler_writes_the_other_exports_and_names_what_to_install(tmp_path, fitted, capsys, monkeypatch):
    from tyrefit import codegen

    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    code, out, err = run(["export", fitted["base"], "--fmu", tmp_path / "t.fmu", "--c", tmp_path / "c",
                          "--casadi", tmp_path / "t.casadi"], capsys)
    line = one_line(err)
    assert code == 2 and "the FMU needs a C compiler and none was found" in line and "install gcc" in line
    assert "--c and --casadi need no compiler" in line
    assert not (tmp_path / "t.fmu").exists()
    assert (tmp_path / "c" / "main.c").exists() and (tmp_path / "t.casadi").exists()
    code, _, err = run(["export", fitted["base"], "--fmu", tmp_path / "t2.fmu", "--fmi", "2"], capsys)
    assert code == 2 and "install gcc" in one_line(err)


def test_an_fmi_version_that_does_not_exist(tmp_path, fitted, capsys):
    code, _, err = run(["export", fitted["base"], "--fmu", tmp_path / "t.fmu", "--fmi", "1"], capsys)
    assert code == 2 and "--fmi 1: use 3 (Model Exchange) or 2 (Co-Simulation)" in one_line(err)


def test_a_casadi_without_the_fmu_export_is_refused_naming_the_version(tmp_path, fitted, capsys, monkeypatch):
    import casadi as ca

    monkeypatch.delattr(ca.DaeBuilder, "compile_fmu")
    code, _, err = run(["export", fitted["base"], "--fmu", tmp_path / "t.fmu"], capsys)
    line = one_line(err)
    assert code == 2 and "needs casadi 3.8.0 or newer" in line and f"casadi {ca.__version__} is installed" in line
    assert not (tmp_path / "t.fmu").exists()


def test_without_fmpy_the_fmu_names_the_extra_and_the_code_exports_still_work(tmp_path, fitted, capsys,
                                                                              monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "fmpy", None)   # import fmpy now fails as if it were not installed
    code, out, err = run(["export", fitted["base"], "--casadi", tmp_path / "t.casadi", "--fmu", tmp_path / "t.fmu"],
                         capsys)
    line = one_line(err)
    assert code == 2 and "pip install 'tyrefit[export]'" in line and "t.casadi written" in line
    assert (tmp_path / "t.casadi").exists() and not (tmp_path / "t.fmu").exists()
