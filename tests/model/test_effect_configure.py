"""Effects configure themselves from the data (Term.configure), and built-ins register like users' effects."""

import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.diagnostics.candidates import library
from tests.support.demo import demo_frame
from tyrefit.model import Parameter, Term, effects
from tyrefit.model.data import DataContext, NotApplicable
from tyrefit.synth.generator import truth_model


def _demo(tmp_path, *, distance=True, name="demo.csv"):
    frame = demo_frame(60.0, lap_time=20.0, lap_length=1234.5)
    if not distance:
        frame = frame.drop(columns=["distance", "lap"])
    path = tmp_path / name
    tio.write_csv(frame, path)
    return path


def test_track_temp_profile_takes_the_lap_length_from_the_recording(tmp_path):
    tel = tio.load(_demo(tmp_path))
    data = DataContext.of(tel)
    # the demo's distance wraps at 1234.5 m; the last sample of a lap is one step short of it
    assert data.lap_length == pytest.approx(1234.5, abs=1234.5 / 2000 + 1e-9)
    assert data.lap_length == tel.lap_length()
    e = effects.get("track_temp_profile").configure(data)
    assert e.config() == {"lap_length": data.lap_length}
    brake = effects.get("brake_heat")
    assert brake.configure(data) is brake  # needs nothing from the data


def test_an_effect_that_needs_a_missing_channel_is_not_applicable(tmp_path):
    tel = tio.load(_demo(tmp_path, distance=False))
    assert np.isnan(tel.lap_length())
    with pytest.raises(NotApplicable, match=r"^track_temp_profile needs a 'distance' channel \(the position on "
                                            r"the lap\); this recording has none$"):
        effects.get("track_temp_profile").configure(DataContext.of(tel))
    names = [e.name for e in library(tel)]
    assert "track_temp_profile" not in names and "brake_heat" in names


def test_the_cli_refuses_an_effect_the_recording_cannot_carry(tmp_path):
    path = _demo(tmp_path, distance=False)
    script = Path(sys.executable).with_name("tyrefit")
    proc = subprocess.run([str(script), "fit", str(path), "--add", "track_temp_profile", "-o",
                           str(tmp_path / "p.yaml")], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert "track_temp_profile needs a 'distance' channel" in proc.stderr + proc.stdout
    assert "Traceback" not in proc.stderr and not (tmp_path / "p.yaml").exists()


def test_the_generator_configures_effects_the_same_way():
    model, _ = truth_model({"track_temp_profile": 6.0}, 4321.0)
    term = next(t for t in model.terms if t.name == "track_temp_profile")
    assert term.config() == {"lap_length": 4321.0}


class CurbHeat(Term):
    """A test-only effect: heat from kerbs at fixed fractions of the lap, configured from the lap length."""

    name = "test_curb_heat"
    into = {"tread": +1}
    parameters = (Parameter("q_curb", 0.0, (0.0, 1e4), "W", "kerb heat"),)

    def __init__(self, lap_length: float = 1.0) -> None:
        super().__init__()
        self.lap_length = lap_length

    def config(self):
        return {"lap_length": self.lap_length}

    def configure(self, data):
        data.require(self.name, "distance", "where the kerbs are")
        return CurbHeat(data.lap_length)

    def heat(self, x):
        return x.p("q_curb") * (1 + ca.cos(2 * ca.pi * x.u("distance") / self.lap_length)) / 2


def test_a_registered_effect_is_a_candidate_configured_like_the_built_ins(tmp_path):
    tel = tio.load(_demo(tmp_path))
    effects.register(CurbHeat)
    try:
        assert effects.names()[-1] == "test_curb_heat"
        cand = next(e for e in library(tel) if e.name == "test_curb_heat")
        assert cand.config() == {"lap_length": tel.lap_length()}
    finally:
        effects._REGISTRY.pop("test_curb_heat")
