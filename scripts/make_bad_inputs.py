"""Write the bad-input corpus: malformed telemetry, parameter files, options and output paths.

Every case is made from the bundled files and says what the CLI must do with it: its exit
code and a fragment of its message. ``tests/test_bad_input_corpus.py`` runs each case through
the installed ``tyrefit`` console script and checks that, and that no traceback appears and no
file in the corpus changes.

    python scripts/make_bad_inputs.py OUTDIR      # writes OUTDIR/<case>/... and OUTDIR/cases.yaml
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "telemetry"

#: seconds of the bundled lap kept in the small CSV most cases start from
SHORT_SECONDS = 30.0


@dataclass
class Case:
    """One bad input: the command (``{d}`` is the case's folder, ``{base}`` the shared inputs)."""

    name: str
    kind: str
    args: list[str]
    code: int
    fragment: str
    env: dict[str, str] = field(default_factory=dict)

    def argv(self, root: Path) -> list[str]:
        return [a.replace("{d}", str(root / self.name)).replace("{base}", str(root / "base")) for a in self.args]


def _csv_parts(path: Path) -> tuple[list[str], pd.DataFrame]:
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    comments = [ln for ln in lines if ln.startswith("#")]
    frame = pd.read_csv(path, comment="#")
    return comments, frame


def _write_csv(path: Path, comments: list[str], frame: pd.DataFrame) -> None:
    path.write_text("".join(comments) + frame.to_csv(index=False, float_format="%.6g"), encoding="utf-8")


def _base(root: Path) -> dict:
    """The shared, valid inputs: a short CSV, the bundled MCAP lap, and a parameter file."""
    base = root / "base"
    base.mkdir(parents=True, exist_ok=True)
    comments, frame = _csv_parts(SAMPLES / "lap.csv")
    short = frame[frame["time"] <= frame["time"].iloc[0] + SHORT_SECONDS].copy()
    _write_csv(base / "short.csv", comments, short)
    shutil.copy(SAMPLES / "lap.mcap", base / "lap.mcap")
    _params_file(base / "good.yaml")
    return {"comments": comments, "frame": short}


def _params_file(path: Path) -> None:
    """A valid parameter file for all four corners (Table 1 values), written as ``tyrefit fit`` does."""
    from tyrefit.model.constants import TABLE1

    corners = {}
    for c, values in TABLE1.items():
        corners[c] = {
            "parameters": {n: {"value": float(v), "stderr": None, "unit": u, "bounds": b, "at_bound": False}
                           for (n, u, b), v in zip((("p1", "1", [0.0, 1.0]), ("p2", "1", [0.0, 1.0]),
                                                    ("p3", "W m^-2 K^-1", [1.0, 5000.0])),
                                                   (values["p1"], values["p2"], values["p3"]))},
            "initial_state": {"tread_temp_C": 80.0, "carcass_temp_C": 80.0},
            "fit": {"rmse_C": 0.5, "converged": True},
        }
    doc = {"schema": {"name": "tyrefit.params", "version": 1},
           "model": {"name": "tread-carcass", "version": "2",
                     "terms": ["friction", "convection", "track_conduction", "tread_carcass", "deflection"],
                     "sensors": [], "effects": []},
           "corners": corners, "provenance": {"inputs": [], "command": "scripts/make_bad_inputs.py"}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


def _params_variant(folder: Path, change: Callable[[dict], None], name: str = "p.yaml") -> None:
    doc = yaml.safe_load((folder.parent / "base" / "good.yaml").read_text())
    change(doc)
    (folder / name).write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


def _csv_variant(folder: Path, ctx: dict, change: Callable[[pd.DataFrame], pd.DataFrame | None],
                 name: str = "t.csv") -> None:
    frame = ctx["frame"].copy()
    out = change(frame)
    _write_csv(folder / name, ctx["comments"], out if isinstance(out, pd.DataFrame) else frame)


def _text(folder: Path, name: str, data: str | bytes) -> None:
    p = folder / name
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        p.write_text(data, encoding="utf-8")


def _mcap_cut(folder: Path, n: int) -> None:
    (folder / "t.mcap").write_bytes((SAMPLES / "lap.mcap").read_bytes()[:n])


def _mcap_patch(folder: Path, offset_from: str, patch: Callable[[bytearray], None]) -> None:
    data = bytearray((SAMPLES / "lap.mcap").read_bytes())
    patch(data)
    (folder / "t.mcap").write_bytes(bytes(data))


def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the top-level records of an intact MCAP file."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op = data[pos]
        n = int.from_bytes(data[pos + 1:pos + 9], "little")
        out.append((pos, op, n))
        if op == 0x0F:  # footer
            break
        pos += 9 + n
    return out


def _corrupt_chunk(data: bytearray) -> None:
    chunks = [r for r in _records(bytes(data)) if r[1] == 0x06]
    off, _, n = chunks[len(chunks) // 2]
    mid = off + 9 + n // 2
    data[mid:mid + 64] = bytes(64)


def _absurd_length(data: bytearray) -> None:
    chunks = [r for r in _records(bytes(data)) if r[1] == 0x06]
    off = chunks[len(chunks) // 2][0]
    data[off + 1:off + 9] = (2**63 - 5).to_bytes(8, "little")


TERMS_OK = '''from tyrefit.model import Parameter, Term
import pathlib

pathlib.Path(__file__).with_name("ran.txt").write_text("the term file ran")


class KerbHeat(Term):
    """Heat from kerb strikes above 6 kN of load."""
    name = "kerb_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_kerb", 0.0, (0.0, 1.0), "m s^-1", "heat per newton of excess load"),)

    def heat(self, x):
        return x.p("k_kerb") * x.smooth_pos(x.u("fz") - 6000.0, 10.0)
'''

TERMS_BAD = '''from tyrefit.model import Parameter, Term


class Broken(Term):
    name = "broken"
    into = {"tread": +1}
    parameters = ()

    def __init__(self):
        raise RuntimeError("needs a config file")

    def heat(self, x):
        return 0


class Raises(Term):
    name = "raises"
    into = {"tread": +1}
    parameters = ()

    def heat(self, x):
        raise ZeroDivisionError("oops in heat")


class NotFinite(Term):
    name = "not_finite"
    into = {"tread": +1}
    parameters = (Parameter("k_nan", 1.0, (0.0, 2.0), "W", "a heat flow that is not a number"),)

    def heat(self, x):
        return x.p("k_nan") * (x.u("fz") - x.u("fz")) / (x.u("fz") - x.u("fz"))
'''


def _user_term_params(folder: Path) -> None:
    """A parameter file that names a user term beside it, with the term's true hash."""
    import hashlib

    _text(folder, "my_terms.py", TERMS_OK)
    digest = hashlib.sha256((folder / "my_terms.py").read_bytes()).hexdigest()

    def add(doc):
        doc["model"]["terms"].append("kerb_heat")
        doc["model"]["effects"] = [{"name": "kerb_heat", "source": "my_terms.py:KerbHeat", "sha256": digest}]
        for block in doc["corners"].values():
            block["parameters"]["k_kerb"] = {"value": 0.0, "unit": "m s^-1"}

    _params_variant(folder, add)


def cases() -> list[tuple[Case, Callable[[Path, dict], None] | None]]:
    """Every case with the function that writes its files into its folder."""
    S, M, G = "{base}/short.csv", "{base}/lap.mcap", "{base}/good.yaml"
    c: list[tuple[Case, Callable[[Path, dict], None] | None]] = []

    def add(case: Case, setup: Callable[[Path, dict], None] | None = None) -> None:
        c.append((case, setup))

    # --- usage errors
    add(Case("unknown_option", "usage", ["fit", S, "--bogus"], 2, "No such option: --bogus"))
    add(Case("unknown_command", "usage", ["fitt", S], 2, "No such command 'fitt'"))
    add(Case("bad_loss", "usage", ["fit", S, "--loss", "bogus"], 2, "loss 'bogus' is unknown; use one of linear"))
    add(Case("max_evals_text", "usage", ["fit", S, "--max-evals", "abc"], 2, "Invalid value for '--max-evals'"))
    add(Case("max_evals_zero", "usage", ["fit", S, "--max-evals", "0"], 2, "max evaluations 0: give a whole number"))
    add(Case("missing_params_option", "usage", ["diagnose", S], 2, "Missing option '--params'"))
    add(Case("missing_argument", "usage", ["fit"], 2, "Missing argument 'files'"))
    add(Case("laps_backwards", "usage", ["fit", S, "--laps", "3-1"], 2, "--laps '3-1'"))
    add(Case("bad_corner", "usage", ["fit", S, "--corners", "XX"], 2, "unknown corner(s) XX"))
    add(Case("fix_without_value", "usage", ["fit", S, "--fix", "p2"], 2, "--fix 'p2': use NAME=VALUE"))
    add(Case("start_outside_bounds", "usage", ["fit", S, "--start", "p3=-5"], 2,
             "start p3=-5 is outside the bounds of p3, [1, 5000]"))
    add(Case("start_nan", "usage", ["fit", S, "--start", "p1=nan"], 2, "start p1=nan: not a finite number"))
    add(Case("start_carcass_absurd", "usage", ["fit", S, "--start", "carcass0=1e308"], 2,
             "start carcass0=1e+308 is outside the bounds of carcass0"))
    add(Case("carcass0_nan", "usage", ["simulate", S, "--params", G, "--carcass0", "nan"], 2,
             "initial carcass temperature nan: give a temperature from -50 to 250"))
    add(Case("carcass0_huge", "usage", ["simulate", S, "--params", G, "--carcass0", "1e308"], 2,
             "initial carcass temperature 1e+308"))
    add(Case("race_grid_tiny", "usage", ["race", "--params", G, "--grid", "0.01", "-o", "{d}/out"], 2,
             "the grid step must be between 0.5 and 50 m"))
    add(Case("unknown_effect", "usage", ["fit", S, "--add", "brake_hat"], 2, "did you mean brake_heat"))
    add(Case("laps_huge_range", "usage", ["fit", S, "--laps", "1-99999999999"], 2, "(at most 10000 laps)"))
    add(Case("lengths_text", "usage", ["strategy", "--params", G, "--race-laps", "3", "--lengths", "abc", "-o",
                                       "{d}/out"], 2, "--lengths 'abc': use lap numbers"))
    add(Case("strategy_no_laps", "usage", ["strategy", "--params", G, "--race-laps", "0", "-o", "{d}/out"], 2,
             "the race needs a whole number of laps from 1 to 200, got 0"))
    add(Case("race_track_too_short", "usage", ["race", "--params", G, "--track", "{d}/t.csv", "-o", "{d}/out"], 2,
             "1 distinct points; a closed track needs at least 8"), lambda d, ctx: _text(d, "t.csv", "x_m,y_m\n1,2\n"))
    add(Case("race_compound_not_yaml", "usage", ["race", "--params", G, "--compound", "{d}/c.yaml", "-o",
                                                 "{d}/out"], 2, "c.yaml: not valid YAML"),
        lambda d, ctx: _text(d, "c.yaml", "name: [unclosed\n"))
    add(Case("race_unknown_compound", "usage", ["race", "--params", G, "--compound", "hypersoft", "-o", "{d}/out"],
             2, "unknown compound 'hypersoft'"))

    # --- outputs
    add(Case("output_is_input", "output", ["fit", "{d}/x.csv", "-o", "{d}/x.csv"], 2,
             "is the input file"), lambda d, ctx: shutil.copy(d.parent / "base" / "short.csv", d / "x.csv"))
    add(Case("json_is_input", "output", ["diagnose", "{d}/x.csv", "--params", G, "--json", "{d}/x.csv"], 2,
             "is the input file"), lambda d, ctx: shutil.copy(d.parent / "base" / "short.csv", d / "x.csv"))
    add(Case("json_is_params", "output", ["diagnose", S, "--params", "{d}/p.yaml", "--json", "{d}/p.yaml"], 2,
             "is the input file"), lambda d, ctx: shutil.copy(d.parent / "base" / "good.yaml", d / "p.yaml"))
    add(Case("output_via_symlink_to_input", "output", ["fit", "{d}/x.csv", "-o", "{d}/link.yaml"], 2,
             "is the input file"), lambda d, ctx: (shutil.copy(d.parent / "base" / "short.csv", d / "x.csv"),
                                                   os.symlink(d / "x.csv", d / "link.yaml")))
    add(Case("output_missing_folder", "output", ["fit", S, "-o", "{d}/typo/p.yaml"], 2,
             "does not exist (create it first"))
    add(Case("output_is_folder", "output", ["fit", S, "-o", "{d}"], 2, "is a folder; give a file name"))
    add(Case("output_under_a_file", "output", ["fit", S, "-o", "{d}/f.txt/p.yaml"], 2, "is a file, not a folder"),
        lambda d, ctx: _text(d, "f.txt", "a file"))
    add(Case("output_read_only_file", "output", ["fit", S, "-o", "{d}/old.yaml"], 2, "exists and is read-only"),
        lambda d, ctx: (_text(d, "old.yaml", "old output\n"), os.chmod(d / "old.yaml", 0o444)))
    add(Case("output_unwritable_folder", "output", ["fit", S, "-o", "/proc/tyrefit-p.yaml"], 2,
             "its folder '/proc' is not writable"))
    add(Case("plot_is_a_file", "output", ["fit", S, "--plot", "{d}/f.txt"], 2, "is a file, not a folder"),
        lambda d, ctx: _text(d, "f.txt", "a file"))
    add(Case("report_missing_folder", "output", ["report", S, "--params", G, "-o", "{d}/nope/r.html"], 2,
             "does not exist"))
    add(Case("race_output_is_a_file", "output", ["race", "--params", G, "-o", "{d}/f.txt"], 2,
             "is a file, not a folder"), lambda d, ctx: _text(d, "f.txt", "a file"))
    add(Case("cache_is_a_file", "output", ["fit", S, "--corners", "FL"], 2, "is a file, not a folder; point "
             "TYREFIT_CACHE at a folder", env={"TYREFIT_CACHE": "{d}/cache"}),
        lambda d, ctx: _text(d, "cache", "not a folder"))
    add(Case("old_output_kept_on_bad_start", "output", ["fit", S, "--start", "p1=7", "-o", "{d}/old.yaml"], 2,
             "start p1=7 is outside the bounds"), lambda d, ctx: _text(d, "old.yaml", "old output\n"))

    # --- parameter files
    def params_case(name, change, fragment):
        add(Case(name, "params", ["simulate", S, "--params", "{d}/p.yaml"], 2, fragment),
            lambda d, ctx: _params_variant(d, change))

    params_case("params_stderr_text", lambda doc: doc["corners"]["FL"]["parameters"]["p1"].update(stderr="n/a"),
                "corners.FL.parameters.p1.stderr: not a number ('n/a')")
    params_case("params_parameters_list", lambda doc: doc["corners"]["FL"].update(parameters=[1, 2]),
                "corners.FL.parameters: expected a mapping")
    params_case("params_initial_state_text", lambda doc: doc["corners"]["RR"].update(initial_state="hot"),
                "corners.RR.initial_state: expected a mapping")
    params_case("params_provenance_list", lambda doc: doc.update(provenance=["x"]),
                "provenance: expected a mapping")
    params_case("params_p1_seven", lambda doc: doc["corners"]["FL"]["parameters"]["p1"].update(value=7),
                "corners.FL.parameters.p1.value: 7 is outside the bounds of p1")
    params_case("params_p3_negative", lambda doc: doc["corners"]["FR"]["parameters"]["p3"].update(value=-250),
                "corners.FR.parameters.p3.value: -250 is outside the bounds of p3")
    params_case("params_schema", lambda doc: doc["schema"].update(name="other"), "not a tyrefit parameter file")
    params_case("params_version", lambda doc: doc["schema"].update(version=9), "schema.version: 9 is not supported")
    params_case("params_model_version", lambda doc: doc["model"].update(version="9"),
                "model.version '9' is not supported")
    params_case("params_model_option", lambda doc: doc["model"].update(options={"c_s_beyond_alpha_c": "clip"}),
                "model.options: model option c_s_beyond_alpha_c='clip' is not allowed")
    params_case("params_no_value", lambda doc: doc["corners"]["FL"]["parameters"]["p2"].pop("value"),
                "corners.FL.parameters.p2: missing key 'value'")
    params_case("params_bad_unit", lambda doc: doc["corners"]["FL"]["parameters"]["p3"].update(unit="bogons"),
                "unknown unit 'bogons'")
    params_case("params_carcass_absurd",
                lambda doc: doc["corners"]["FL"]["initial_state"].update(carcass_temp_C=1e308),
                "is not a plausible tyre temperature")
    params_case("params_unknown_term", lambda doc: doc["model"].update(terms=["friction", "warp_drive"]),
                "unknown effect 'warp_drive'")
    add(Case("params_binary", "params", ["simulate", S, "--params", "{d}/p.yaml"], 2,
             "not a text (UTF-8) file"), lambda d, ctx: _text(d, "p.yaml", b"\x89PNG\r\n\x1a\n\x00\xff\xfe\x00"))
    add(Case("params_not_yaml", "params", ["simulate", S, "--params", "{d}/p.yaml"], 2, "not valid YAML"),
        lambda d, ctx: _text(d, "p.yaml", "corners: [unclosed\n"))
    add(Case("params_python_tag", "params", ["simulate", S, "--params", "{d}/p.yaml"], 2, "not valid YAML"),
        lambda d, ctx: _text(d, "p.yaml", "!!python/object/apply:os.system ['touch ran.txt']\n"))
    add(Case("params_missing", "params", ["simulate", S, "--params", "{d}/none.yaml"], 2, "not found"))
    add(Case("params_folder", "params", ["simulate", S, "--params", "{d}"], 2, "is a folder, not a file"))
    add(Case("params_untrusted_term", "params", ["simulate", S, "--params", "{d}/p.yaml"], 2,
             "is Python code in my_terms.py:KerbHeat"), lambda d, ctx: _user_term_params(d))
    add(Case("params_changed_term", "params", ["simulate", S, "--params", "{d}/p.yaml", "--trust-terms"], 2,
             "has changed: its sha256 is"),
        lambda d, ctx: (_user_term_params(d), _text(d, "my_terms.py", TERMS_OK + "\n# edited\n")))
    add(Case("race_negative_p3", "params", ["race", "--params", "{d}/p.yaml", "-o", "{d}/out"], 2,
             "corners.FL.parameters.p3.value: -5 is outside the bounds"),
        lambda d, ctx: _params_variant(d, lambda doc: doc["corners"]["FL"]["parameters"]["p3"].update(value=-5)))

    # --- plug-ins
    def plugin(name, spec, fragment):
        add(Case(name, "plugin", ["fit", S, "--corners", "FL", "--add", "{d}/" + spec, "-o", "{d}/out.yaml"], 2,
                 fragment),
            lambda d, ctx: _text(d, "terms.py", TERMS_BAD))

    plugin("plugin_constructor_raises", "terms.py:Broken", "creating Broken() failed: RuntimeError: needs a config")
    plugin("plugin_heat_raises", "terms.py:Raises", "building the model failed: ZeroDivisionError: oops in heat")
    plugin("plugin_not_finite", "terms.py:NotFinite", "the model gives non-finite temperatures at the starting")
    plugin("plugin_missing_class", "terms.py:Nope", "has no 'Nope'")
    add(Case("plugin_syntax_error", "plugin", ["fit", S, "--add", "{d}/t.py:X", "-o", "{d}/out.yaml"], 2, "importing"),
        lambda d, ctx: _text(d, "t.py", "def broken(:\n"))
    add(Case("plugin_missing_file", "plugin", ["fit", S, "--add", "{d}/none.py:X", "-o", "{d}/out.yaml"], 2,
             "not found"))

    # --- physically impossible telemetry
    def tel_case(name, change, code, fragment, cmd="fit"):
        args = ["fit", "{d}/t.csv", "-o", "{d}/out.yaml"] if cmd == "fit" else ["inspect", "{d}/t.csv"]
        add(Case(name, "physics", args, code, fragment), lambda d, ctx: _csv_variant(d, ctx, change))

    def all_fz_negative(f):
        for c in ("FL", "FR", "RL", "RR"):
            f[f"fz_{c}"] = -f[f"fz_{c}"].abs()

    tel_case("fz_negative_everywhere", all_fz_negative, 2, "no corner is usable")
    tel_case("speed_zero", lambda f: f.__setitem__("speed", 0.0), 2, "the car never moves")
    tel_case("time_in_ms", lambda f: f.__setitem__("time", f["time"] * 1000.0), 2, "median sample interval")
    tel_case("time_times_1e300", lambda f: f.__setitem__("time", f["time"] * 1e300), 2, "median sample interval")
    tel_case("tread_in_kelvin", lambda f: [f.__setitem__(f"tread_temp_{c}", f[f"tread_temp_{c}"] + 273.15)
                                          for c in ("FL", "FR", "RL", "RR")], 2, "looks like Kelvin")

    def inf_readings(f):
        rows = f.index[f["tread_temp_FL"].notna()][:7]
        f.loc[rows, "tread_temp_FL"] = np.inf

    tel_case("inf_readings_counted", inf_readings, 0, "7 infinite reading(s) dropped", cmd="inspect")

    def spikes(f):
        rows = f.index[f["tread_temp_RR"].notna()][10:13]
        f.loc[rows, "tread_temp_RR"] = 400.0

    tel_case("tread_spikes_dropped", spikes, 0, "3 reading(s) outside the plausible -40 to 250 °C", cmd="inspect")

    def backwards(f):
        f.loc[f.index[50], "time"] = f["time"].iloc[10]

    tel_case("time_backwards", backwards, 2, "time")

    # --- CSV files
    def csv_file(name, data, code, fragment, cmd="inspect"):
        add(Case(name, "csv", [cmd, "{d}/t.csv"], code, fragment),
            lambda d, ctx: _text(d, "t.csv", data(d) if callable(data) else data))

    short_text = lambda d: (d.parent / "base" / "short.csv").read_text(encoding="utf-8")  # noqa: E731
    csv_file("csv_bom", lambda d: "\ufeff" + short_text(d), 0, "Canonical channels per corner")
    csv_file("csv_utf16", lambda d: short_text(d).encode("utf-16"), 2, "UTF-16")
    csv_file("csv_empty", "", 2, "the file is empty")
    csv_file("csv_binary", bytes(range(256)) * 64, 2, "binary content")
    csv_file("csv_header_only", lambda d: _header_line(short_text(d)) + "\n", 2, "a header but no data rows")
    csv_file("csv_short_row", lambda d: _drop_field(short_text(d), line=200), 2, "line 200")
    csv_file("csv_long_row", lambda d: _add_field(short_text(d), line=300), 2, "line 300")
    csv_file("csv_many_columns", "time," + ",".join(f"c{i}" for i in range(100_000)) + "\n0," + "1," * 99_999 + "1\n",
             2, "columns")
    csv_file("csv_huge_header", "time," + ",".join(f"c{i}" for i in range(2_000_000)) + "\n", 2,
             "header line longer than 1 MiB")
    csv_file("csv_missing_column", lambda d: _drop_column(short_text(d), "speed"), 2, "speed")
    csv_file("csv_text_in_numbers", lambda d: short_text(d).replace("\n1.", "\nabc", 1), 2, "holds a non-number")
    add(Case("csv_folder", "csv", ["inspect", "{d}/folder"], 2, "folder"),
        lambda d, ctx: (d / "folder").mkdir())
    add(Case("csv_symlink_loop", "csv", ["inspect", "{d}/loop.csv"], 2, "symbolic link loop"),
        lambda d, ctx: (os.symlink(d / "loop2.csv", d / "loop.csv"), os.symlink(d / "loop.csv", d / "loop2.csv")))
    add(Case("csv_dangling_link", "csv", ["inspect", "{d}/dangling.csv"], 2, "dangling"),
        lambda d, ctx: os.symlink(d / "gone.csv", d / "dangling.csv"))
    add(Case("csv_fifo", "csv", ["inspect", "{d}/pipe.csv"], 2, "not a regular file"),
        lambda d, ctx: os.mkfifo(d / "pipe.csv"))
    add(Case("csv_missing_file", "csv", ["inspect", "{d}/none.csv"], 2, "no such file"))
    add(Case("map_missing", "csv", ["inspect", S, "--map", "{d}/none.yaml"], 2, "none.yaml"))
    add(Case("map_not_yaml", "csv", ["inspect", S, "--map", "{d}/m.yaml"], 2, "m.yaml"),
        lambda d, ctx: _text(d, "m.yaml", "channels: [unclosed\n"))
    add(Case("map_unknown_unit", "csv", ["inspect", S, "--map", "{d}/m.yaml"], 2, "furlongs"),
        lambda d, ctx: _text(d, "m.yaml", "channels:\n  speed: {column: speed, unit: furlongs}\n"))

    # --- MCAP files
    size = (SAMPLES / "lap.mcap").stat().st_size
    add(Case("mcap_magic_cut", "mcap", ["inspect", "{d}/t.mcap"], 2, "cut off inside its magic bytes"),
        lambda d, ctx: _mcap_cut(d, 5))
    add(Case("mcap_header_only", "mcap", ["inspect", "{d}/t.mcap"], 2, "no complete message could be recovered"),
        lambda d, ctx: _mcap_cut(d, 40))
    add(Case("mcap_cut_in_indexes", "mcap", ["inspect", "{d}/t.mcap"], 0, "truncated"),
        lambda d, ctx: _mcap_cut(d, 159091))
    add(Case("mcap_cut_in_summary", "mcap", ["inspect", "{d}/t.mcap"], 0, "usable corners: FL, FR, RL, RR"),
        lambda d, ctx: _mcap_cut(d, size - 200))
    add(Case("mcap_corrupt_chunk", "mcap", ["inspect", "{d}/t.mcap"], 0, "corrupt"),
        lambda d, ctx: _mcap_patch(d, "chunk", _corrupt_chunk))
    add(Case("mcap_absurd_length", "mcap", ["inspect", "{d}/t.mcap"], 0, "corrupt"),
        lambda d, ctx: _mcap_patch(d, "length", _absurd_length))
    add(Case("mcap_named_csv", "mcap", ["inspect", "{d}/t.csv"], 0, "format mcap"),
        lambda d, ctx: shutil.copy(SAMPLES / "lap.mcap", d / "t.csv"))
    c.extend(_more_cases())
    return c


#: further cases, one module per group of surfaces beside this file; each defines
#: ``cases(corpus)`` (``corpus`` is this module, for ``Case`` and the helpers) returning (case, setup) pairs
MORE_CASE_MODULES = ("bad_inputs_security.py", "bad_inputs_surfaces.py")


def _more_cases() -> list[tuple[Case, Callable[[Path, dict], None] | None]]:
    out = []
    for file in MORE_CASE_MODULES:
        spec = importlib.util.spec_from_file_location(file[:-3], Path(__file__).with_name(file))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        out.extend(module.cases(sys.modules[__name__]))
    return out


def _header_line(text: str) -> str:
    return next(ln for ln in text.split("\n") if ln and not ln.startswith("#"))


def _lines(text: str) -> list[str]:
    return text.split("\n")


def _data_line(lines: list[str], line: int) -> int:
    """Index of 1-based file line ``line``, checked to be a data row."""
    i = line - 1
    if lines[i].startswith("#") or not lines[i]:
        raise ValueError(f"line {line} is not a data row")
    return i


def _drop_field(text: str, line: int) -> str:
    lines = _lines(text)
    i = _data_line(lines, line)
    lines[i] = lines[i].rsplit(",", 1)[0]
    return "\n".join(lines)


def _add_field(text: str, line: int) -> str:
    lines = _lines(text)
    i = _data_line(lines, line)
    lines[i] = lines[i] + ",1.0"
    return "\n".join(lines)


def _drop_column(text: str, name: str) -> str:
    lines = _lines(text)
    head = next(i for i, ln in enumerate(lines) if ln and not ln.startswith("#"))
    cols = lines[head].split(",")
    k = cols.index(name)
    out = []
    for i, ln in enumerate(lines):
        if i < head or not ln:
            out.append(ln)
        else:
            parts = ln.split(",")
            out.append(",".join(parts[:k] + parts[k + 1:]))
    return "\n".join(out)


def build(root: Path) -> list[Case]:
    """Write every case's files under ``root``; the shared inputs go in ``root/base``."""
    root = Path(root)
    ctx = _base(root)
    out = []
    for case, setup in cases():
        folder = root / case.name
        folder.mkdir(parents=True, exist_ok=True)
        if setup is not None:
            setup(folder, ctx)
        case.env = {k: v.replace("{d}", str(folder)) for k, v in case.env.items()}
        out.append(case)
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    root = Path(argv[0])
    built = build(root)
    doc = [{"name": c.name, "kind": c.kind, "args": c.args, "code": c.code, "fragment": c.fragment,
            **({"env": c.env} if c.env else {})} for c in built]
    (root / "cases.yaml").write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True), encoding="utf-8")
    print(f"{len(built)} cases written to {root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
