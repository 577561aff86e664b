"""`tyrefit derive` and `tyrefit fit --car` through the installed console script."""

import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import yaml

import tyrefit.io as tio
from tyrefit.derived_fit import motion_only
from tyrefit.io import write_mcap
from tyrefit.synth.generator import generate
from tyrefit.vehicle.carfile import sample_car_path

SCRIPT = Path(sys.executable).with_name("tyrefit")


@pytest.fixture(scope="module")
def motion_file(tmp_path_factory):
    """One lap as a club logger records it: speed, accelerations and tread temperatures only."""
    root = tmp_path_factory.mktemp("derive")
    generate(1, seed=11).write(root / "full.mcap")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tel = motion_only(tio.load(root / "full.mcap"))
    frame = tel.data.copy()
    for name in tel.measured.columns:
        frame[name] = frame[name].where(tel.measured[name])
    return write_mcap(frame.reset_index(), root / "motion.mcap")


def _run(*args, cwd):
    return subprocess.run([str(SCRIPT), *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_derive_writes_the_wheel_inputs_and_marks_them(motion_file, tmp_path):
    out = tmp_path / "derived.mcap"
    proc = _run("derive", motion_file, "--car", sample_car_path(), "-o", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "derived 24 channel(s)" in proc.stdout
    tel = tio.load(out)
    assert {f"fz_{c}" for c in ("FL", "FR", "RL", "RR")} <= set(tel.meta.derived)
    assert tel.meta.provenance["car_description"].endswith("sample_car.yaml")


def test_fit_with_a_car_records_derived_inputs_and_the_input_uncertainty(motion_file, tmp_path):
    out = tmp_path / "p.yaml"
    proc = _run("fit", motion_file, "--car", sample_car_path(), "--corners", "FL", "--input-uncertainty",
                "-o", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "[[Input uncertainty]]" in proc.stdout and "FL p1" in proc.stdout
    derived = yaml.safe_load(out.read_text())["provenance"]["inputs"][0]["derived"]
    assert "fz_FL" in derived and "slip_angle_FL" in derived


def test_input_uncertainty_needs_a_car_and_a_bad_car_file_is_refused(motion_file, tmp_path):
    proc = _run("fit", motion_file, "--input-uncertainty", "-o", tmp_path / "p.yaml", cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "--input-uncertainty needs --car: it refits under perturbed car parameters" in proc.stderr
    bad = tmp_path / "car.yaml"
    bad.write_text("mass: heavy\n")
    proc = _run("derive", motion_file, "--car", bad, "-o", tmp_path / "d.mcap", cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and str(bad) in proc.stderr
    assert not (tmp_path / "d.mcap").exists()
