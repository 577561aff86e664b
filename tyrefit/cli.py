"""Command-line interface: a thin layer over the tyrefit API.

Every command turns a :class:`~tyrefit.exceptions.TyrefitError` into a one- or
two-line message on stderr and exit code 2 (``--debug`` shows the traceback);
a fit that does not converge exits with code 1.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

from .exceptions import FitError, TyrefitError, TyrefitWarning

app = typer.Typer(
    name="tyrefit",
    help="Fit tyre thermal models to lap telemetry, find what they miss, feed a race optimiser.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)

@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
) -> None:
    """tyrefit: fit tyre thermal models to telemetry (``--debug`` is read by :func:`main`)."""


def print_warnings(messages: list[str]) -> None:
    for msg in messages:
        err_console.print(f"[yellow]warning:[/yellow] {msg}", highlight=False, soft_wrap=True)


def _error(message: str, code: int) -> None:
    err_console.print(f"[red]error:[/red] {message}", highlight=False, soft_wrap=True, markup=True)
    raise SystemExit(code)


def main(argv: Optional[list[str]] = None) -> None:
    """Console-script entry point: every failure a user can meet ends in a short message, not a traceback.

    Exit codes: 0 done; 1 a fit did not converge; 2 bad input, usage or output path; 3 an internal
    error (a bug: the message says how to report it); 130 interrupted.
    """
    from rich.markup import escape

    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    with warnings.catch_warnings():
        # tyrefit warnings are collected in the results and printed by the commands
        warnings.simplefilter("ignore", TyrefitWarning)
        try:
            code = app(args=args, standalone_mode=False, prog_name="tyrefit")
        except FitError as exc:
            if debug:
                raise
            _error(escape(str(exc)), 1)
        except TyrefitError as exc:
            if debug:
                raise
            _error(escape(str(exc)), 2)
        except (typer.Abort, KeyboardInterrupt):
            err_console.print("aborted")
            raise SystemExit(130)
        except typer.Exit as exc:
            raise SystemExit(exc.exit_code)
        except typer.exceptions.TyperException as exc:  # click's usage errors (typer vendors click)
            if debug:
                raise
            _usage_error(exc)
        except MemoryError:
            _error("out of memory; try fewer laps or files, or a coarser --grid", 2)
        except Exception as exc:
            if debug:
                raise
            _error(escape(f"internal error: {type(exc).__name__}: {exc}. This is a bug in tyrefit: please report "
                          "it with the command and `--debug` output"), 3)
    if isinstance(code, int) and code:
        raise SystemExit(code)


def _usage_error(exc: Exception) -> None:
    """A usage error as one or two lines: the message, and where to find help."""
    from rich.markup import escape

    message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    ctx = getattr(exc, "ctx", None)
    hint = ""
    if ctx is not None and getattr(ctx, "command_path", None):
        hint = f" (see {ctx.command_path} --help)"
    _error(escape(message + hint), int(getattr(exc, "exit_code", 2) or 2))


# --- commands are registered below, one section per command ---------------



# --- inspect ------------------------------------------------------------------
def _fmt(x: Optional[float], spec: str = ".4g", none: str = "-") -> str:
    return none if x is None else format(x, spec)


def _print_inspect(report: dict) -> None:
    from rich.table import Table

    console.print(f"[bold]{report['file']}[/bold]  format {report['format']}, channel map "
                  f"{report['channel_map']}, sha256 {report['sha256'][:12]}…", highlight=False)
    table = Table(title="Channels and topics in the file", title_justify="left", pad_edge=False)
    table.add_column("column / topic / field", overflow="fold", ratio=3)
    table.add_column("Hz", justify="right", no_wrap=True, min_width=5)
    table.add_column("unit / type", overflow="fold", ratio=2)
    table.add_column("dur s", justify="right", no_wrap=True, min_width=6)
    table.add_column("missing", justify="right", no_wrap=True, min_width=7)
    table.add_column("loaded as", overflow="fold", ratio=2)
    for e in report["source_channels"]:
        miss = e["missing_share"]
        topic = e["kind"] == "topic"
        table.add_row(f"[bold]{e['name']}[/bold]" if topic else e["name"], _fmt(e["rate_hz"]),
                      f"[dim]{e['detail']}[/dim]" if topic else (e["unit"] or ""), _fmt(e["duration_s"], ".2f"),
                      "" if topic or miss is None else f"{100 * miss:.1f}%", e["canonical"] or "")
    console.print(table)

    marks = {"present": "[green]yes[/green]", "missing": "[red]missing[/red]", "empty": "[yellow]empty[/yellow]"}
    canon = Table(title="Canonical channels per corner", title_justify="left")
    canon.add_column("channel")
    canon.add_column("required")
    for c in ("FL", "FR", "RL", "RR"):
        canon.add_column(c)
    for base, status in report["canonical"]["per_corner"].items():
        canon.add_row(base, status["required"], *(marks.get(status[c], status[c]) for c in ("FL", "FR", "RL", "RR")))
    console.print(canon)
    single = ", ".join(f"{k}: {marks.get(v, v)}" for k, v in report["canonical"]["channels"].items())
    console.print(f"Other canonical channels: {single}", highlight=False)

    if report["rows"]:
        console.print(f"Grid: {report['rows']} rows at {_fmt(report['grid_rate_hz'])} Hz, "
                      f"{_fmt(report['duration_s'], '.2f')} s, {len(report['segments'])} segment(s); "
                      f"usable corners: {', '.join(report['corners_usable'])}", highlight=False)
    laps = report["laps"]
    if laps:
        lt = Table(title=f"Laps: {len(laps)}", title_justify="left")
        for col in ("lap", "start s", "time s", "complete"):
            lt.add_column(col, justify="right")
        for lap in laps:
            lt.add_row(str(lap["lap"]), f"{lap['t_start']:.2f}", f"{lap['duration_s']:.3f}",
                       "yes" if lap["complete"] else "no")
        console.print(lt)
    elif report["error"]:
        console.print("Laps: unknown (the file could not be loaded, see the error below)")
    else:
        console.print("Laps: none found (no lap or distance channel)")
    if report["warnings"]:
        console.print("[bold yellow]Quality warnings[/bold yellow]")
        for w in report["warnings"]:
            console.print(f"  [yellow]•[/yellow] {w}", highlight=False, soft_wrap=True)
    else:
        console.print("Quality warnings: none")
    for note in report["info"]:
        console.print(f"  note: {note}", highlight=False, soft_wrap=True)


@app.command()
def inspect(
    file: str = typer.Argument(..., help="Telemetry file (MCAP or CSV)."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map: YAML file or preset name "
                                                           "(canonical, motec_example)."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON on stdout."),
) -> None:
    """Show what a telemetry file holds: channels, rates, units, gaps, laps, quality warnings."""
    import json as _json

    from .exceptions import TelemetryError
    from .io.inspect import inspect_file

    report = inspect_file(file, map_)
    if as_json:
        typer.echo(_json.dumps(report, indent=2))
    else:
        _print_inspect(report)
    if report["error"]:
        raise TelemetryError(report["error"])


# --- shared option parsing ------------------------------------------------------
#: the most laps a lap range may name (a season of stints, far below what would exhaust memory)
MAX_LAPS = 10_000


def parse_laps(text: Optional[str], option: str = "--laps") -> Optional[list[int]]:
    """'2-6' -> [2..6] (both ends), '1,3,5-7' -> [1, 3, 5, 6, 7]."""
    from .exceptions import TyrefitError

    if not text:
        return None
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                a, b = (int(v) for v in part.split("-", 1))
                if b < a or b - a > MAX_LAPS:
                    raise ValueError
                out.extend(range(a, b + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise TyrefitError(f"{option} {text!r}: use lap numbers from 1 and ranges like 2-6 or 1,3,5-7 "
                               f"(at most {MAX_LAPS} laps)") from None
    if not out:
        raise TyrefitError(f"{option} {text!r}: give at least one lap")
    if min(out) < 1:
        raise TyrefitError(f"{option} {text!r}: laps are numbered from 1")
    return sorted(set(out))


def parse_assignments(items: Optional[list[str]], option: str) -> dict[str, float]:
    from .exceptions import TyrefitError

    out: dict[str, float] = {}
    for item in items or []:
        for part in item.split(","):
            name, sep, value = part.partition("=")
            try:
                if not sep:
                    raise ValueError
                out[name.strip()] = float(value)
            except ValueError:
                raise TyrefitError(f"{option} {part!r}: use NAME=VALUE, e.g. {option} p2=0") from None
    return out


def parse_corners(text: Optional[str]) -> Optional[list[str]]:
    from .exceptions import TyrefitError

    if not text:
        return None
    corners = [c.strip().upper() for c in text.split(",") if c.strip()]
    bad = [c for c in corners if c not in ("FL", "FR", "RL", "RR")]
    if bad:
        raise TyrefitError(f"--corners: unknown corner(s) {', '.join(bad)}; use FL, FR, RL, RR")
    return corners


def build_model(add: Optional[list[str]], tel):
    """The baseline model plus --add effects (library names or path.py:Name)."""
    from .model import ThermalModel
    from .model import effects as fx
    from .model.data import DataContext

    data = DataContext.of(tel)
    extra = [fx.get(spec).configure(data) for spec in add or []]
    return ThermalModel().add(*extra) if extra else ThermalModel()


TRUST_HELP = "Allow the user terms (Python code) that the parameter file names to run."
RACE_FILES = ("laps.csv", "traces.csv", "race.yaml")
STRATEGY_FILES = ("stints.csv", "plans.csv", "sensitivity.csv", "strategy.yaml", "strategy.png")


def _code_files(specs: Optional[list[str]]) -> list[str]:
    """The Python files named by ``file.py:Name`` specs (inputs too: never written over)."""
    return [s.rpartition(":")[0] for s in specs or [] if ":" in s]


def _guard(inputs: list[Optional[str]], files: Optional[dict] = None, folders: Optional[dict] = None) -> None:
    """Refuse outputs that would overwrite an input or cannot be written, before any work."""
    from .outputs import check_outputs

    check_outputs(inputs, files, folders)


def _save_plots(figures: dict, folder: str) -> None:
    from .outputs import output_folder
    from .report.plots import save

    out = output_folder(folder, "--plot")
    for name, fig in figures.items():
        save(fig, out / name)


def _load_all(files: list[str], map_: Optional[str]):
    from .io import load

    tels = []
    for f in files:
        tel = load(f, map_)
        print_warnings([f"{f}: {w}" for w in tel.meta.warnings])
        tels.append(tel)
    return tels


def _progress(total: int, description: str):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("[progress.description]{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                    console=err_console, transient=True)


def gap_line(plans: list[dict]) -> str:
    """'gaps: 33 integrated, tread re-anchored (longest 0.9 s); ...' for the runs of one corner, or ''."""
    counts: dict[str, list] = {}
    for plan in plans:
        for action, d in plan["gaps"].items():
            entry = counts.setdefault(action, [0, 0.0])
            entry[0] += d["count"]
            entry[1] = max(entry[1], d["longest_s"])
    if not counts:
        return ""
    tau = ", ".join(f"{plan['tread_time_constant_s']:.1f}" for plan in plans)
    parts = [f"{n} {action} (longest {longest:.2g} s)" for action, (n, longest) in counts.items()]
    return f"gaps (tread time constant {tau} s): " + "; ".join(parts)


def print_fit_tables(result) -> None:
    from rich.table import Table

    for c, f in result.corners.items():
        t = Table(title=f"{c}: RMSE {f.rmse:.3f} °C, bias {f.bias:+.3f} °C, max {f.max_error:.2f} °C, "
                        f"{f.n_samples} samples, converged {'yes' if f.converged else '[red]NO[/red]'}",
                  title_justify="left")
        t.add_column("parameter")
        t.add_column("value", justify="right")
        t.add_column("± stderr", justify="right")
        t.add_column("unit")
        t.add_column("note")
        for e in f.params.values():
            se = f"{e.stderr:.3g}" if e.stderr is not None else "-"
            t.add_row(e.name, f"{e.value:.6g}", se, e.unit, e.note)
        for i, st in enumerate(f.initial_states):
            key = "carcass0" if len(f.initial_states) == 1 else f"carcass0[{i + 1}]"
            j = f.correlation_names.index(key) if key in f.correlation_names else None
            se = "-"
            if j is not None and f.covariance[j, j] == f.covariance[j, j]:
                se = f"{f.covariance[j, j] ** 0.5:.3g}"
            t.add_row(key, f"{st['carcass_temp_C']:.2f}", se, "°C", "initial carcass")
        console.print(t)
        strong = [(abs(f.correlation[i, j]), f.correlation_names[i], f.correlation_names[j], f.correlation[i, j])
                  for i in range(len(f.correlation_names)) for j in range(i + 1, len(f.correlation_names))
                  if f.correlation[i, j] == f.correlation[i, j] and abs(f.correlation[i, j]) >= 0.9]
        if strong:
            console.print("  strongly correlated: " + ", ".join(f"{a}/{b} {r:+.2f}" for _, a, b, r in sorted(strong, reverse=True))
                          + f" (condition number {f.condition_number:.3g})", highlight=False)
        gap_text = gap_line(f.gaps)
        if gap_text:
            console.print(f"  {gap_text}", highlight=False)
    for c, why in result.skipped.items():
        console.print(f"[yellow]{c} skipped:[/yellow] {why}", highlight=False)


# --- fit ------------------------------------------------------------------------
@app.command()
def fit(
    files: list[str] = typer.Argument(..., help="Telemetry file(s); several files are runs sharing parameters."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map (YAML file or preset name)."),
    corners: Optional[str] = typer.Option(None, "--corners", help="Corners to fit, e.g. FL,RR (default all)."),
    laps: Optional[str] = typer.Option(None, "--laps", help="Laps to fit, e.g. 2-6 (both ends included)."),
    fix: Optional[list[str]] = typer.Option(None, "--fix", help="Hold a parameter, e.g. --fix p2=0 (repeatable)."),
    start: Optional[list[str]] = typer.Option(None, "--start", help="Starting value, e.g. --start p3=300."),
    add: Optional[list[str]] = typer.Option(None, "--add", help="Extra effect: library name or file.py:Name."),
    loss: str = typer.Option("linear", "--loss", help="linear, soft_l1, huber, cauchy (robust to spikes)."),
    estimate_tread0: bool = typer.Option(False, "--estimate-tread0", help="Estimate the initial tread too."),
    output: Optional[str] = typer.Option(None, "-o", "--output", help="Parameter YAML (default <file>.params.yaml)."),
    plot: Optional[str] = typer.Option(None, "--plot", help="Folder for one PNG per corner."),
    force: bool = typer.Option(False, "--force", help="Write the parameter file even if a fit did not converge."),
    max_evals: int = typer.Option(200, "--max-evals", help="Most model evaluations per corner."),
    report_: Optional[str] = typer.Option(None, "--report", help="Also write an HTML report here."),
    model_option: Optional[list[str]] = typer.Option(
        None, "--model-option", help="Departure from the printed equations, NAME=VALUE (docs/model.md), "
        "e.g. c_s_beyond_alpha_c=saturate (repeatable)."),
    tread_after_gap: str = typer.Option(
        "reanchor", "--tread-after-gap", help="After a gap cut from the data: reanchor the tread to the next "
        "readings, or bridge (keep the integrated tread); docs/telemetry.md."),
    integrate_gaps: float = typer.Option(
        10.0, "--integrate-gaps-up-to", help="Integrate through gaps up to this many tread time constants "
        "(inputs bridged); longer gaps carry the states."),
) -> None:
    """Fit p1-p3 (and any added effect) per corner; write an importable parameter YAML."""
    import time

    from . import params as P
    from .exceptions import FitError
    from .fit import FitOptions
    from .fit import fit as run_fit

    t0 = time.perf_counter()
    out = Path(output) if output else Path(Path(files[0]).stem + ".params.yaml")
    _guard([*files, map_, *_code_files(add)], {"-o": out, "--report": report_},
           {"--plot": (plot, [f"fit_{c}.png" for c in ("FL", "FR", "RL", "RR")])})
    from .model.options import ModelOptions
    from .model.simulator import GapPolicy

    options = FitOptions(fix=parse_assignments(fix, "--fix"), start=parse_assignments(start, "--start"),
                         loss=loss, estimate_tread0=estimate_tread0, max_nfev=max_evals,
                         gaps=GapPolicy(integrate_up_to_tau=integrate_gaps, tread_after_gap=tread_after_gap))

    model_options = ModelOptions.parse(model_option) if model_option else None
    tels = _load_all(files, map_)
    model = build_model(add, tels[0])
    if model_options is not None:
        model = model.with_options(model_options)
    wanted = parse_corners(corners)
    n = len(wanted or [c for c in ("FL", "FR", "RL", "RR") if c in tels[0].corners])
    with _progress(n, "fitting") as prog:
        task = prog.add_task("fitting corners", total=n)
        result = run_fit(tels, model=model, corners=wanted, laps=parse_laps(laps), options=options,
                         progress=lambda c: prog.advance(task))
    print_fit_tables(result)
    bad = [c for c, f in result.corners.items() if not f.converged]
    if plot:
        from .report.plots import fit_figure

        _save_plots({f"fit_{c}.png": fit_figure(f) for c, f in result.corners.items()}, plot)
        console.print(f"plots written to {plot}/fit_<corner>.png", highlight=False)
    if bad and not force:
        reasons = "; ".join(f"{c}: {result.corners[c].message}" for c in bad)
        raise FitError(f"the fit did not converge for {', '.join(bad)} ({reasons}); no parameter file written "
                       "(use --force to write it marked converged: false)")
    P.write(result, out)
    console.print(f"parameters written to {out} ({time.perf_counter() - t0:.1f} s)", highlight=False)
    if report_:
        from .report.html import fit_report_html

        fit_report_html(result, tels, report_)
        console.print(f"report written to {report_}", highlight=False)


# --- simulate -------------------------------------------------------------------
@app.command()
def simulate(
    file: str = typer.Argument(..., help="Telemetry file to replay the parameters over."),
    params_: str = typer.Option(..., "--params", help="Parameter YAML written by tyrefit fit."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map (YAML file or preset name)."),
    laps: Optional[str] = typer.Option(None, "--laps", help="Laps to compare, e.g. 2-6."),
    carcass0: Optional[float] = typer.Option(None, "--carcass0", help="Initial carcass [°C] (default from the file)."),
    plot: Optional[str] = typer.Option(None, "--plot", help="Folder for one PNG per corner."),
    as_json: bool = typer.Option(False, "--json", help="Print the RMSE table as JSON."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Replay fitted parameters over another recording (validation) and print the RMSE per corner."""
    import json as _json

    from rich.table import Table

    from . import params as P
    from .validate import replay

    _guard([file, params_, map_], folders={"--plot": (plot, [f"simulate_{c}.png" for c in ("FL", "FR", "RL", "RR")])})
    pf = P.load(params_, trust_terms=trust_terms)
    tel = _load_all([file], map_)[0]
    rows = replay(pf, tel, laps=parse_laps(laps), carcass0=carcass0)
    if as_json:
        typer.echo(_json.dumps({c: r.summary() for c, r in rows.items()}, indent=2))
        return
    t = Table(title=f"{file} replayed with {params_}", title_justify="left")
    for col in ("corner", "RMSE °C", "bias °C", "max °C", "fitted RMSE °C", "samples", "initial carcass °C"):
        t.add_column(col, justify="right")
    for c, r in rows.items():
        t.add_row(c, f"{r.rmse:.3f}", f"{r.bias:+.3f}", f"{r.max_error:.2f}",
                  f"{r.fitted_rmse:.3f}" if r.fitted_rmse is not None else "-", str(r.n_samples), f"{r.carcass0:.1f}")
    console.print(t)
    if plot:
        from .report.plots import fit_figure

        _save_plots({f"simulate_{c}.png": fit_figure(r.fit, title=f"{c} replayed: RMSE {r.rmse:.2f} °C "
                                                                  f"(fitted {r.fitted_rmse or float('nan'):.2f} °C)")
                     for c, r in rows.items()}, plot)


# --- synth ----------------------------------------------------------------------
@app.command()
def synth(
    output: Optional[str] = typer.Option(None, "-o", "--output", help="Output .mcap or .csv file."),
    laps: int = typer.Option(1, "--laps", help="Number of laps (a continuous stint)."),
    effect: Optional[list[str]] = typer.Option(None, "--effect", help="Hidden effect NAME[=magnitude] (repeatable)."),
    seed: int = typer.Option(0, "--seed", help="Random seed (laps, noise, dropouts)."),
    noise: float = typer.Option(0.5, "--noise", help="Tread sensor noise [°C]."),
    temp_rate: float = typer.Option(50.0, "--temp-rate", help="Tread sensor rate [Hz]."),
    rate: float = typer.Option(100.0, "--rate", help="Force/grid rate [Hz]."),
    carcass: bool = typer.Option(False, "--carcass", help="Also log a carcass (TPMS) temperature."),
    dropouts: float = typer.Option(0.0, "--dropouts", help="Share of tread readings lost in bursts."),
    list_effects: bool = typer.Option(False, "--list-effects", help="List the effects and exit."),
    no_truth: bool = typer.Option(False, "--no-truth", help="Do not write the .truth.yaml file beside it."),
) -> None:
    """Generate synthetic telemetry with known thermal truth and optional hidden effects."""
    from rich.table import Table

    from .exceptions import TyrefitError
    from .model import effects as fx
    from .synth.generator import SensorSpec, generate

    if list_effects:
        t = Table(title="Effects (tyrefit synth --effect NAME[=magnitude], tyrefit fit --add NAME)",
                  title_justify="left")
        t.add_column("name", no_wrap=True)
        t.add_column("parameter = default", no_wrap=True)
        t.add_column("tread alone", no_wrap=True)
        t.add_column("what it is", overflow="fold")
        for name in fx.names():
            i = fx.info(name)
            t.add_row(name, f"{i.primary} = {i.default_magnitude:g} {i.unit}",
                      "yes" if i.tread_identifiable else "hardly", f"{i.kind}: {i.summary}")
        console.print(t)
        return
    if not output:
        raise TyrefitError("tyrefit synth needs -o FILE (.mcap or .csv)")
    _guard([], {"-o": output, "truth file": None if no_truth else output + ".truth.yaml"})
    spec = SensorSpec(noise_C=noise, rate_hz=temp_rate, carcass=carcass, dropout_share=dropouts)
    with err_console.status(f"simulating {laps} lap(s)…"):
        syn = generate(laps, seed=seed, effects=effect, sensor=spec, rate_hz=rate)
        paths = syn.write(output, truth_file=not no_truth)
    f = syn.figures()
    console.print(f"wrote {', '.join(str(p) for p in paths)}", highlight=False)
    console.print(f"lap times (s): {', '.join(f'{x:.3f}' for x in f['lap_times_s'])}; peak lateral "
                  f"{f['peak_lateral_g']:.2f} g; peak braking {f['peak_braking_g']:.2f} g; top speed "
                  f"{f['top_speed_kmh']:.0f} km/h", highlight=False)
    t = Table(title="per wheel", title_justify="left")
    for col in ("corner", "Fz min N", "Fz max N", "tread lap mean °C", "tread peak °C", "carcass end °C"):
        t.add_column(col, justify="right")
    for c in ("FL", "FR", "RL", "RR"):
        lo, hi = f["fz_range_N"][c]
        t.add_row(c, f"{lo:.0f}", f"{hi:.0f}", ", ".join(f"{v:.1f}" for v in f["tread_lap_mean_C"][c]),
                  f"{f['tread_peak_C'][c]:.1f}", f"{f['carcass_end_C'][c]:.1f}")
    console.print(t)


# --- diagnose -------------------------------------------------------------------
@app.command()
def diagnose(
    file: str = typer.Argument(..., help="Telemetry file."),
    params_: str = typer.Option(..., "--params", help="Parameter YAML written by tyrefit fit."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map (YAML file or preset name)."),
    corners: Optional[str] = typer.Option(None, "--corners", help="Corners to diagnose, e.g. FL,RR."),
    candidate: Optional[list[str]] = typer.Option(None, "--candidate",
                                                  help="Extra candidate: file.py:Name (repeatable)."),
    json_out: Optional[str] = typer.Option(None, "--json", help="Write the diagnosis as JSON here."),
    report_: Optional[str] = typer.Option(None, "--report", help="Write an HTML report here."),
    no_stability: bool = typer.Option(False, "--no-stability", help="Skip the lap-by-lap refits."),
    discover: Optional[str] = typer.Option(None, "--discover", help="Folder: find the missing term by sparse "
                                                                      "regression, write DIR/discovered.py."),
    holdout_laps: Optional[str] = typer.Option(None, "--holdout-laps", help="Laps that judge a discovered term "
                                                                              "(default: the last complete lap)."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Where the model fails, and which physical effect is missing (ranked candidate effects)."""
    import json as _json

    from rich.table import Table

    from . import params as P
    from .diagnostics import diagnose as run

    _guard([file, params_, map_, *_code_files(candidate)], {"--json": json_out, "--report": report_},
           {"--discover": (discover, ["discovered.py"])})
    held = parse_laps(holdout_laps, "--holdout-laps")
    pf = P.load(params_, trust_terms=trust_terms)
    tel = _load_all([file], map_)[0]
    wanted = parse_corners(corners)
    n = len(wanted or [c for c in pf.corners if c in tel.corners])
    with _progress(n, "diagnosing") as prog:
        task = prog.add_task("diagnosing corners", total=n)
        d = run(tel, pf, corners=wanted, extra=candidate or (), stability=not no_stability,
                progress=lambda c: prog.advance(task), discover=discover, holdout_laps=held)
    for c, cd in d.corners.items():
        console.print(f"[bold]{c}[/bold]: {_verdict_text(cd)} — RMSE {cd.rmse_C:.3f} °C against a noise floor of "
                      f"{_floor_text(cd.noise_floor_C)} °C, best refit explains {_share_text(cd.explained_share)} "
                      f"of the structured variance; whiteness p {cd.whiteness_p:.2g}, "
                      f"repeatability {100 * cd.repeatability:.0f} %", highlight=False)
        t = Table(show_header=True, title_justify="left")
        t.add_column("candidate", no_wrap=True)
        for col in ("pred. RMSE °C", "refit RMSE °C", "χ² (dof)", "p (Bonf.)", "signal left"):
            t.add_column(col, justify="right")
        t.add_column("verdict", overflow="fold")
        for cand in cd.candidates[:6]:
            outside = cand.direction == "outside bounds"
            verdict = ("outside bounds" if outside else
                       "absorbed by " + cand.correlated_with if cand.absorbed else
                       "too weak here" if not cand.detectable else
                       "significant" if cand.p_value_corrected < 0.01 else "-")
            refit = cand.refit.get("rmse_C") if cand.refit else None
            t.add_row(cand.name, "not reachable" if outside else f"{cand.predicted_rmse_C:.3f}",
                      f"{refit:.3f}" if refit is not None else "-", f"{cand.statistic:.4g} ({cand.dof})",
                      f"{cand.p_value_corrected:.2g}", f"{100 * cand.surviving_share:.1f}%", verdict)
        console.print(t)
        if cd.regimes:
            console.print("  error lives where (share of the structured variance, p): "
                          + "; ".join(_regime_text(g) for g in cd.regimes[:3])
                          + f"; missing heat in: {cd.missing_heat_location or 'nowhere significant'}",
                          highlight=False, soft_wrap=True, markup=False)
        for a in cd.advice[:3]:
            console.print(f"  → {a}", highlight=False, soft_wrap=True)
        if cd.discovered is not None:
            console.print("  discovered: " + cd.discovered.describe(), highlight=False, soft_wrap=True, markup=False)
            if cd.discovered.kept and cd.discovered.file:
                console.print(f"  → add it: tyrefit fit {file} --add {cd.discovered.file}:{cd.discovered.class_name}",
                              highlight=False, soft_wrap=True, markup=False)
    if json_out:
        from .outputs import atomic_write_text

        atomic_write_text(json_out, _json.dumps(_jsonable(d.summary()), indent=1))
        console.print(f"diagnosis written to {json_out}", highlight=False)
    if report_:
        from .report.html import diagnosis_report_html

        diagnosis_report_html(d, tel, report_)
        console.print(f"report written to {report_}", highlight=False)


_VERDICT_STYLE = {"clean": "[green]clean[/green]", "explained": "[yellow]explained[/yellow]",
                  "partly_explained": "[red]partly explained[/red]", "unexplained": "[red]unexplained[/red]"}


def _verdict_text(cd) -> str:
    """The corner's verdict, coloured for the console."""
    return _VERDICT_STYLE.get(cd.verdict, cd.verdict)


def _floor_text(floor: float) -> str:
    """A noise floor in °C ("-" when it could not be estimated)."""
    return f"{floor:.3f}" if floor == floor else "-"


def _share_text(share: Optional[float]) -> str:
    """An explained share as a percentage ("-" when there is none)."""
    return "-" if share is None else f"{100 * share:.0f} %"


def _regime_text(g) -> str:
    """One regime for the console: ``|slip_angle| > 0.14 rad (41 %, p 3e-18)``."""
    return f"{g.text} ({100 * g.share:.0f} %, p {g.p_value:.1g})"


def _jsonable(obj):
    import math as _m

    import numpy as _np

    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (_np.floating, float)):
        v = float(obj)
        return v if _m.isfinite(v) else None
    if isinstance(obj, (_np.integer,)):
        return int(obj)
    if isinstance(obj, _np.bool_):
        return bool(obj)
    return obj


# --- compare --------------------------------------------------------------------
@app.command()
def compare(
    params_files: list[str] = typer.Argument(..., help="Parameter YAML files, the baseline first."),
    data: str = typer.Option(..., "--data", help="Telemetry file to compare on."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map (YAML file or preset name)."),
    holdout_laps: Optional[str] = typer.Option(None, "--holdout-laps", help="Held-out laps, e.g. 7-10."),
    corners: Optional[str] = typer.Option(None, "--corners", help="Corners, e.g. FL,RR."),
    report_: Optional[str] = typer.Option(None, "--report", help="Write an HTML report here."),
    as_json: bool = typer.Option(False, "--json", help="Print the comparison as JSON."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """RMSE before/after on fitted and held-out laps, ΔAIC/BIC, new parameters, residuals overlaid."""
    import json as _json

    from rich.table import Table

    from . import params as P
    from .compare import compare as run
    from .compare import verdict

    _guard([*params_files, data, map_], {"--report": report_})
    pfs = [P.load(p, trust_terms=trust_terms) for p in params_files]
    tel = _load_all([data], map_)[0]
    holdout = parse_laps(holdout_laps, "--holdout-laps") or []
    rows = run(pfs, tel, holdout=holdout, corners=parse_corners(corners))
    if as_json:
        typer.echo(_json.dumps(_jsonable({c: {"models": [m.summary() for m in ms], "verdict": verdict(ms)}
                                          for c, ms in rows.items()}), indent=1))
        return
    for c, ms in rows.items():
        t = Table(title=f"{c}", title_justify="left")
        for col in ("model", "fitted RMSE °C", "held-out RMSE °C", "k", "AIC", "BIC"):
            t.add_column(col)
        for m in ms:
            t.add_row(m.label, f"{m.rmse_fit:.3f}", f"{m.rmse_holdout:.3f}" if m.rmse_holdout is not None else "-",
                      str(m.k), f"{m.aic:.1f}", f"{m.bic:.1f}")
        console.print(t)
        for m in ms[1:]:
            for n, e in m.new_parameters.items():
                se = f" ± {e['stderr']:.3g}" if e.get("stderr") else ""
                console.print(f"  new parameter {n} = {e['value']:.4g}{se} {e.get('unit', '')}", highlight=False)
        console.print(f"  → {verdict(ms)}", highlight=False, soft_wrap=True)
    if report_:
        from .report.html import compare_report_html
        from .report.plots import compare_figure

        figs = [compare_figure(c, [(m.label, m.residuals) for m in ms]) for c, ms in rows.items()]
        table = {c: [dict(m.summary(), verdict=verdict(ms)) for m in ms] for c, ms in rows.items()}
        compare_report_html(table, figs, report_, {"data": f"{data} (sha256 {tel.meta.sha256[:16]}…)",
                                                    "parameter files": ", ".join(params_files),
                                                    "held-out laps": holdout or "none"})
        console.print(f"report written to {report_}", highlight=False)


# --- report ---------------------------------------------------------------------
@app.command()
def report(
    file: str = typer.Argument(..., help="Telemetry file."),
    params_: str = typer.Option(..., "--params", help="Parameter YAML written by tyrefit fit."),
    output: str = typer.Option("reports/report.html", "-o", "--output", help="HTML file to write."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map (YAML file or preset name)."),
    corners: Optional[str] = typer.Option(None, "--corners", help="Corners, e.g. FL,RR."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """One self-contained HTML report: parameters, fit plots, heat flows, diagnosis, what to try next."""
    from . import params as P
    from .diagnostics import diagnose as run
    from .report.html import diagnosis_report_html

    _guard([file, params_, map_], {"-o": output})
    pf = P.load(params_, trust_terms=trust_terms)
    tel = _load_all([file], map_)[0]
    with err_console.status("diagnosing…"):
        d = run(tel, pf, corners=parse_corners(corners))
    diagnosis_report_html(d, tel, output, params_file=pf)
    console.print(f"report written to {output}", highlight=False)


# --- race -----------------------------------------------------------------------
def _race_progress(status):
    """An IPOPT iteration callback that updates a rich status line."""
    import time as _t

    t0 = _t.perf_counter()

    def report(stage: str, it: int, obj: float, viol: float) -> None:
        status.update(f"[bold]{stage}[/bold]: IPOPT iteration {it}, objective {obj:.5g}, "
                      f"constraint violation {viol:.1e}, {_t.perf_counter() - t0:.0f} s")

    return report


@app.command()
def race(
    params_: str = typer.Option(..., "--params", help="Parameter YAML written by tyrefit fit."),
    laps: int = typer.Option(15, "--laps", help="Number of laps."),
    compound: str = typer.Option("supersoft", "--compound", help="Compound name (supersoft, medium) or YAML file."),
    no_wear: bool = typer.Option(False, "--no-wear", help="No tyre wear (grip at the wear curve's peak)."),
    wear_scale: float = typer.Option(1.0, "--wear-scale", help="Factor on the compound's wear rate."),
    grid: float = typer.Option(5.0, "--grid", help="Grid step along the race line [m]."),
    tread0: float = typer.Option(60.0, "--tread0", help="Initial tread temperature [°C]."),
    carcass0: float = typer.Option(60.0, "--carcass0", help="Initial carcass temperature [°C]."),
    wear0: float = typer.Option(0.0, "--wear0", help="Initial wear [mm]."),
    track: Optional[str] = typer.Option(None, "--track", help="Track CSV (x_m,y_m rows); default Catalunya."),
    check: int = typer.Option(5, "--check", help="Re-simulate on a grid this many times finer (0: skip)."),
    output: str = typer.Option(..., "-o", "--output", help="Output folder."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Minimum race time over N laps with tyre temperatures (and wear) managed by the optimiser."""
    from rich.table import Table

    from . import params as P
    from .race import PAPER, RaceOptions, resimulate, solve_race, write_results

    _guard([params_, track, compound], folders={"-o": (output, RACE_FILES)})
    pf = P.load(params_, trust_terms=trust_terms)
    trk = None
    if track:
        from .vehicle import Track

        trk = Track.from_csv(track)
    opts = RaceOptions(laps=laps, ds=grid, tread0=tread0, carcass0=carcass0, wear0=wear0, wear=not no_wear,
                       wear_scale=wear_scale)
    with err_console.status("building the race problem…") as status:
        sol = solve_race(pf, opts, compound=compound, track=trk, progress=_race_progress(status))
        chk = resimulate(sol, check) if check else None
        status.update("writing results…")
        write_results(sol, output, chk, params_path=params_)
    lt = sol.lap_times
    t = Table(title=f"{laps} laps, {sol.model.compound.name}, "
                    f"{'no wear' if no_wear else f'wear x{wear_scale:g}'}, grid {sol.grid.ds:.2f} m",
              title_justify="left")
    for col in ("lap", "time s", "delta s", "tread mean °C (FL FR RL RR)", "carcass mean °C", "wear mm"):
        t.add_column(col, justify="right")
    from .race import lap_table

    tab = lap_table(sol)
    for _, r in tab.iterrows():
        t.add_row(str(int(r["lap"])), f"{r['time_s']:.3f}", f"{r['delta_s']:.3f}",
                  " ".join(f"{r[f'tread_mean_C_{c}']:.0f}" for c in ("FL", "FR", "RL", "RR")),
                  " ".join(f"{r[f'carcass_mean_C_{c}']:.0f}" for c in ("FL", "FR", "RL", "RR")),
                  " ".join(f"{r[f'wear_end_mm_{c}']:.2f}" for c in ("FL", "FR", "RL", "RR")))
    console.print(t)
    fastest = int(lt.argmin()) + 1
    console.print(f"fastest lap {fastest}: {lt.min():.3f} s, last lap delta {lt[-1] - lt.min():.3f} s "
                  f"(paper, no wear: fastest lap {PAPER['fastest_lap']} in {PAPER['fastest_lap_s']} s, plateau "
                  f"≈ {PAPER['plateau_delta_s']} s after ≈ {PAPER['plateau_after_laps']} laps)", highlight=False)
    if chk is not None:
        s = chk.summary()
        console.print(f"check on a {check}x finer grid: lap times differ by at most {s['max_abs_lap_time_diff_s']:.4f} s, "
                      f"worst friction-ellipse violation {100 * s['ellipse_violation']:.2f} %", highlight=False)
    console.print(f"results written to {output}/ (laps.csv, race.yaml, traces.csv, *.png) in {sol.seconds:.1f} s",
                  highlight=False)


# --- strategy -------------------------------------------------------------------
@app.command()
def strategy(
    params_: str = typer.Option(..., "--params", help="Parameter YAML written by tyrefit fit."),
    race_laps: int = typer.Option(..., "--race-laps", help="Laps of the race."),
    pit_loss: float = typer.Option(20.0, "--pit-loss", help="Time lost by a pit stop [s]."),
    compound: Optional[list[str]] = typer.Option(None, "--compound", help="Compound(s) to choose from "
                                                                          "(repeatable; default supersoft, medium)."),
    max_stops: int = typer.Option(2, "--max-stops", help="Largest number of stops considered."),
    lengths: Optional[str] = typer.Option(None, "--lengths", help="Stint lengths to solve, e.g. 1-10 or 2,4,6,8 "
                                                                  "(others interpolated; default 1..race laps)."),
    two_compounds: bool = typer.Option(False, "--two-compounds", help="Use at least two compounds (F1 rule)."),
    wear_scale: float = typer.Option(1.0, "--wear-scale", help="Factor on the compounds' wear rates."),
    grid: float = typer.Option(10.0, "--grid", help="Grid step along the race line [m]."),
    tread0: float = typer.Option(60.0, "--tread0", help="Tread temperature of new tyres [°C]."),
    carcass0: float = typer.Option(60.0, "--carcass0", help="Carcass temperature of new tyres [°C]."),
    output: str = typer.Option(..., "-o", "--output", help="Output folder."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Choose pit lap(s) and compounds: optimal stints per length, then the split minimising race time."""
    import pandas as pd
    import yaml
    from rich.table import Table

    from . import params as P
    from .outputs import atomic_write_text
    from .race import RaceOptions
    from .race import strategy as S
    from .report.plots import save

    _guard([params_, *(compound or [])], folders={"-o": (output, STRATEGY_FILES)})
    pf = P.load(params_, trust_terms=trust_terms)
    Ls = parse_laps(lengths, "--lengths")
    opts = RaceOptions(laps=1, ds=grid, tread0=tread0, carcass0=carcass0, wear=True, wear_scale=wear_scale)
    comps = compound or ["supersoft", "medium"]
    with err_console.status("solving stints…") as status:
        curves = S.stint_curves(pf, race_laps, comps, options=opts, lengths=Ls,
                                progress=lambda msg: status.update(f"solving stints: {msg}"))
    allp = S.plans(curves, race_laps, pit_loss, max_stops=max_stops, two_compounds=two_compounds)
    best = allp[0]
    losses = sorted({max(0.0, pit_loss * f) for f in (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)})
    sens = S.pit_loss_sensitivity(curves, race_laps, losses, max_stops=max_stops, two_compounds=two_compounds)
    from .outputs import output_folder

    out = output_folder(output, "-o")
    rows = []
    for name, c in curves.items():
        for L, T in zip(c.lengths, c.times):
            rows.append({"compound": name, "stint_laps": int(L), "stint_time_s": float(T), "mean_lap_s": float(T / L)})
    curve_df = pd.DataFrame(rows)
    atomic_write_text(out / "stints.csv", curve_df.to_csv(index=False, float_format="%.6g"))
    top = pd.DataFrame([{"plan": p.describe(), "stops": p.stops, "pit_laps": " ".join(map(str, p.pit_laps)),
                         "race_time_s": p.race_time, "gap_s": p.race_time - best.race_time} for p in allp[:50]])
    atomic_write_text(out / "plans.csv", top.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(out / "sensitivity.csv", sens.to_csv(index=False, float_format="%.6g"))
    per_stops = {k: next((p for p in allp if p.stops == k), None) for k in range(max_stops + 1)}
    doc = {"race_laps": race_laps, "pit_loss_s": pit_loss, "compounds": list(curves), "grid_m": grid,
           "wear_scale": wear_scale, "best": {"plan": best.describe(), "stints": [list(s) for s in best.stints],
                                               "pit_laps": list(best.pit_laps), "race_time_s": best.race_time},
           "best_by_stops": {k: (None if p is None else {"plan": p.describe(), "race_time_s": p.race_time})
                             for k, p in per_stops.items()},
           "sensitivity": sens.to_dict("records")}
    atomic_write_text(out / "strategy.yaml", yaml.safe_dump(doc, sort_keys=False, width=120))
    save(S.strategy_figure(curves, race_laps, pit_loss, sens), out / "strategy.png")
    t = Table(title=f"{race_laps}-lap race, pit loss {pit_loss:g} s", title_justify="left")
    for col in ("stops", "best plan", "race time s", "gap s"):
        t.add_column(col, justify="right")
    for k, p in per_stops.items():
        if p is not None:
            t.add_row(str(k), p.describe().split(":")[0], f"{p.race_time:.3f}", f"{p.race_time - best.race_time:+.3f}")
    console.print(t)
    ts = Table(title="sensitivity to the pit loss", title_justify="left")
    for col in ("pit loss s", "best plan", "race time s"):
        ts.add_column(col, justify="right")
    for _, r in sens.iterrows():
        ts.add_row(f"{r['pit_loss_s']:.1f}", r["best"].split(":")[0], f"{r['race_time_s']:.3f}")
    console.print(ts)
    console.print(f"best: {best.describe()}; results written to {output}/ (stints.csv, plans.csv, sensitivity.csv, "
                  "strategy.yaml, strategy.png)", highlight=False)
