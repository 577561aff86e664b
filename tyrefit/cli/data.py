"""Commands on telemetry: inspect, fit, simulate, synth."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from ..exceptions import TyrefitError
from ..report import terminal as show
from .app import app, console, err_console
from .common import (TRUST_HELP, code_files, guard, load_all, parse_assignments, parse_corners,
                     parse_laps, per_corner, progress, save_plots, write_json)

MAP_HELP = "Channel map (YAML file or preset name)."


@app.command()
def inspect(
    file: str = typer.Argument(..., help="Telemetry file (MCAP or CSV)."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map: YAML file or preset name "
                                                           "(canonical, motec_example)."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON on stdout."),
) -> None:
    """Show what a telemetry file holds: channels, rates, units, gaps, laps, quality warnings."""
    from ..exceptions import TelemetryError
    from ..io.inspect import inspect_file
    from ..outputs import json_text

    report = inspect_file(file, map_)
    if as_json:
        typer.echo(json_text(report, indent=2))
    else:
        show.inspect(console, report)
    if report["error"]:
        raise TelemetryError(report["error"])


@app.command()
def fit(
    files: list[str] = typer.Argument(..., help="Telemetry file(s); several files are runs sharing parameters."),
    map_: Optional[str] = typer.Option(None, "--map", help=MAP_HELP),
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
    car: Optional[str] = typer.Option(None, "--car", help="Car description YAML: derive the wheel inputs the "
                                                          "logger lacks from speed and accelerations (docs/car.md)."),
    input_uncertainty: bool = typer.Option(False, "--input-uncertainty", help="With --car: refit under perturbed "
                                           "car and tyre parameters and other combined-slip laws; report the "
                                           "spread of p1-p3 beside the stderr and record it in the parameter file."),
    json_out: Optional[str] = typer.Option(None, "--json", help="Write the fit (and its input uncertainty) as "
                                           "JSON here."),
) -> None:
    """Fit p1-p3 (and any added effect) per corner; write an importable parameter YAML."""
    from .. import params as P
    from ..fitting import FitOptions
    from ..model.options import ModelOptions
    from ..model.simulator import GapPolicy

    t0 = time.perf_counter()
    out = Path(output) if output else Path(Path(files[0]).stem + ".params.yaml")
    guard([*files, map_, car, *code_files(add)], {"-o": out, "--report": report_, "--json": json_out},
          {"--plot": (plot, per_corner("fit"))})
    for spec in add or []:  # the parameter file must be able to load its terms
        if ":" in spec:
            P.check_term_file(spec.rpartition(":")[0], out.parent, f"--add {spec}")
    options = FitOptions(fix=parse_assignments(fix, "--fix"), start=parse_assignments(start, "--start"),
                         loss=loss, estimate_tread0=estimate_tread0, max_nfev=max_evals,
                         gaps=GapPolicy(integrate_up_to_tau=integrate_gaps, tread_after_gap=tread_after_gap))
    if input_uncertainty and car is None:
        raise TyrefitError("--input-uncertainty needs --car: it refits under perturbed car parameters")
    model_options = ModelOptions.parse(model_option) if model_option else None
    recorded = load_all(files, map_, derived=car is not None)
    wanted = parse_corners(corners)
    from ..derived_fit import fit_recordings

    n = len(wanted or recorded[0].corners)
    with progress(n, "fitting") as prog:
        task = prog.add_task("fitting corners" + (", then under perturbed car and tyre parameters" if input_uncertainty
                                                  else ""), total=n)
        run = fit_recordings(recorded, car=car, add=add or (), corners=wanted, laps=parse_laps(laps),
                             model_options=model_options,
                             options=options, uncertainty=input_uncertainty, progress=lambda c: prog.advance(task))
    result = run.result
    show.fit(console, result.to_dict())
    if run.input_uncertainty is not None:
        console.print(run.input_uncertainty.report(), highlight=False, markup=False)
    if plot:
        from ..report.plots import fit_figure

        save_plots({f"fit_{c}.png": fit_figure(f) for c, f in result.corners.items()}, plot)
        console.print(f"plots written to {plot}/fit_<corner>.png", highlight=False)
    if not force:
        result.require_converged()
    spread = run.to_dict()["input_uncertainty"]
    P.write(result, out, input_uncertainty=spread)
    console.print(f"parameters written to {out} ({time.perf_counter() - t0:.1f} s)", highlight=False)
    if json_out:
        write_json(json_out, {**result.to_dict(), "input_uncertainty": spread}, "fit")
    if report_:
        from ..report.html import fit_report_html

        fit_report_html(result, list(run.telemetry), report_)
        console.print(f"report written to {report_}", highlight=False)


@app.command()
def derive(
    file: str = typer.Argument(..., help="Telemetry with speed, accelerations and tread temperatures."),
    car: str = typer.Option(..., "--car", help="Car description YAML (docs/car.md)."),
    output: str = typer.Option(..., "-o", "--output", help="Canonical MCAP with the derived wheel inputs."),
    map_: Optional[str] = typer.Option(None, "--map", help=MAP_HELP),
    imu_cutoff: float = typer.Option(5.0, "--imu-cutoff", help="Low-pass cut-off of the IMU channels [Hz]."),
) -> None:
    """Estimate the per-wheel loads, forces and slips the logger lacks, from speed, IMU and the car."""
    from ..vehicle.derive import derive_file

    guard([file, car, map_], {"-o": output})
    tel = derive_file(file, car, output, map_, cutoff_hz=imu_cutoff)
    console.print(f"derived {len(tel.meta.derived)} channel(s) ({', '.join(sorted(tel.meta.derived)[:6])}"
                  f"{', …' if len(tel.meta.derived) > 6 else ''}); written to {output}", highlight=False)


@app.command()
def simulate(
    file: str = typer.Argument(..., help="Telemetry file to replay the parameters over."),
    params_: str = typer.Option(..., "--params", help="Parameter YAML written by tyrefit fit."),
    map_: Optional[str] = typer.Option(None, "--map", help=MAP_HELP),
    laps: Optional[str] = typer.Option(None, "--laps", help="Laps to compare, e.g. 2-6."),
    carcass0: Optional[float] = typer.Option(None, "--carcass0", help="Initial carcass [°C] (default: the "
                                             "fitted one on the fitted recording, else estimated)."),
    plot: Optional[str] = typer.Option(None, "--plot", help="Folder for one PNG per corner."),
    as_json: bool = typer.Option(False, "--json", help="Print the RMSE table as JSON."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Replay fitted parameters over another recording (validation) and print the RMSE per corner."""
    from .. import params as P
    from ..fitting import replay_corners
    from ..outputs import json_text

    guard([file, params_, map_], folders={"--plot": (plot, per_corner("simulate"))})
    fm = P.load(params_, trust_terms=trust_terms)
    tel = load_all([file], map_)[0]
    initial = {"carcass_temp_C": carcass0} if carcass0 is not None else "auto"
    rows = replay_corners(fm, tel, laps=parse_laps(laps), initial=initial)
    table = {c: r.to_dict() for c, r in rows.items()}
    if as_json:
        typer.echo(json_text(table, indent=2))
        return
    show.replay(console, table, f"{file} replayed with {params_}")
    if plot:
        from ..report.plots import fit_figure

        save_plots({f"simulate_{c}.png": fit_figure(r.fit, title=f"{c} replayed: RMSE {r.stats.rmse:.2f} °C "
                                                                 f"(fitted {r.fitted.rmse or float('nan'):.2f} °C)")
                    for c, r in rows.items()}, plot)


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
    from dataclasses import asdict

    from ..model import effects as fx
    from ..synth.generator import SensorSpec, generate

    if list_effects:
        show.effects(console, [asdict(fx.info(name)) for name in fx.names()])
        return
    if not output:
        raise TyrefitError("tyrefit synth needs -o FILE (.mcap or .csv)")
    guard([], {"-o": output, "truth file": None if no_truth else output + ".truth.yaml"})
    spec = SensorSpec(noise_C=noise, rate_hz=temp_rate, carcass=carcass, dropout_share=dropouts)
    with err_console.status(f"simulating {laps} lap(s)…"):
        syn = generate(laps, seed=seed, effects=effect, sensor=spec, rate_hz=rate)
        paths = syn.write(output, truth_file=not no_truth)
    show.synth(console, [str(p) for p in paths], syn.figures())
