"""Commands that race the fitted tyres: race, strategy."""

from __future__ import annotations

import time
from typing import Optional

import typer

from ..report import terminal as show
from .app import app, console, err_console
from .common import TLS_HELP, TRUST_HELP, guard, parse_laps, tls_files

PARAMS_HELP = "Parameter YAML written by tyrefit fit."
CAR_HELP = ("Car description YAML to race (default: the car the parameter file was fitted with, else the sample "
            "car); a different car is warned about, naming the keys that differ.")


def _race_car(pf, path: Optional[str]):
    """The car to race and where it came from; the mismatch warning printed once."""
    import warnings

    from ..race.car_choice import CarMismatchWarning, race_car
    from ..vehicle.carfile import load_car
    from .app import print_warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CarMismatchWarning)
        car, info = race_car(pf, load_car(path) if path else None, source=path)
    print_warnings([str(w.message) for w in caught])
    console.print(f"car: {info['source']} (combined slip {info['combined_slip']})", highlight=False)
    return car
RACE_FILES = ("laps.csv", "traces.csv", "race.yaml")


def _solver_status(status):
    """An IPOPT iteration callback that updates a rich status line."""
    t0 = time.perf_counter()

    def report(stage: str, it: int, obj: float, viol: float) -> None:
        status.update(f"[bold]{stage}[/bold]: IPOPT iteration {it}, objective {obj:.5g}, "
                      f"constraint violation {viol:.1e}, {time.perf_counter() - t0:.0f} s")

    return report


@app.command()
def race(
    params_: str = typer.Option(..., "--params", help=PARAMS_HELP),
    laps: int = typer.Option(15, "--laps", help="Number of laps."),
    compound: str = typer.Option("supersoft", "--compound", help="Compound name (supersoft, medium) or YAML file."),
    no_wear: bool = typer.Option(False, "--no-wear", help="No tyre wear (grip at the wear curve's peak)."),
    wear_scale: float = typer.Option(1.0, "--wear-scale", help="Factor on the compound's wear rate."),
    grid: float = typer.Option(5.0, "--grid", help="Grid step along the race line [m]."),
    tread0: float = typer.Option(60.0, "--tread0", help="Initial tread temperature [°C]."),
    carcass0: float = typer.Option(60.0, "--carcass0", help="Initial carcass temperature [°C]."),
    wear0: float = typer.Option(0.0, "--wear0", help="Initial wear [mm]."),
    track: Optional[str] = typer.Option(None, "--track", help="Track CSV (x_m,y_m rows); default Catalunya."),
    check: int = typer.Option(5, "--check", help="Re-simulate on a grid this many times finer, 1-20 (0: skip)."),
    car: Optional[str] = typer.Option(None, "--car", help=CAR_HELP),
    output: str = typer.Option(..., "-o", "--output", help="Output folder."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Minimum race time over N laps with tyre temperatures (and wear) managed by the optimiser."""
    from .. import params as P
    from ..race import RaceOptions, limits, resimulate, solve_race, write_results
    from ..race.results import summary
    from ..vehicle import Track

    limits.race_laps(laps)
    if check:
        limits.check_factor(check)
    guard([params_, track, compound, car], folders={"-o": (output, RACE_FILES)})
    pf = P.load(params_, trust_terms=trust_terms)
    trk = Track.from_csv(track) if track else None
    opts = RaceOptions(laps=laps, ds=grid, tread0=tread0, carcass0=carcass0, wear0=wear0, wear=not no_wear,
                       wear_scale=wear_scale, car=_race_car(pf, car))
    with err_console.status("building the race problem…") as status:
        sol = solve_race(pf, opts, compound=compound, track=trk, progress=_solver_status(status))
        chk = resimulate(sol, check) if check else None
        status.update("writing results…")
        write_results(sol, output, chk, params_path=params_)
    show.race(console, summary(sol, chk, params_path=params_), output)


@app.command()
def strategy(
    params_: str = typer.Option(..., "--params", help=PARAMS_HELP),
    race_laps: int = typer.Option(..., "--race-laps", help="Laps of the race."),
    pit_loss: float = typer.Option(20.0, "--pit-loss", help="Time lost by a pit stop [s]."),
    compound: Optional[list[str]] = typer.Option(None, "--compound", help="Compound(s) to choose from "
                                                                          "(repeatable; default supersoft, medium)."),
    max_stops: Optional[int] = typer.Option(None, "--max-stops", help="Largest number of stops considered, up to "
                                            "10 and fewer than the laps (default 2, or fewer on a short race)."),
    lengths: Optional[str] = typer.Option(None, "--lengths", help="Solve exactly these stint lengths, e.g. 1-10, "
                                          "2,4,6,8 or all (others interpolated); default: chosen adaptively, "
                                          "only those that can change the plan."),
    tolerance: float = typer.Option(0.1, "--tolerance", help="Adaptive lengths: stop once no unsolved stint "
                                    "can beat the best plan by more than this [s]."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address, e.g. "
                                            "tcp://host:8786 (default: a local cluster)."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="Local worker processes (default one "
                                          "per two cores: a solve keeps two busy); with --scheduler, wait until "
                                          "this many have joined."),
    tls_ca: Optional[str] = typer.Option(None, "--tls-ca", help=TLS_HELP["ca"]),
    tls_cert: Optional[str] = typer.Option(None, "--tls-cert", help=TLS_HELP["cert"]),
    tls_key: Optional[str] = typer.Option(None, "--tls-key", help=TLS_HELP["key"]),
    two_compounds: bool = typer.Option(False, "--two-compounds", help="Use at least two compounds (F1 rule)."),
    wear_scale: float = typer.Option(1.0, "--wear-scale", help="Factor on the compounds' wear rates."),
    grid: float = typer.Option(10.0, "--grid", help="Grid step along the race line [m]."),
    tread0: float = typer.Option(60.0, "--tread0", help="Tread temperature of new tyres [°C]."),
    carcass0: float = typer.Option(60.0, "--carcass0", help="Carcass temperature of new tyres [°C]."),
    car: Optional[str] = typer.Option(None, "--car", help=CAR_HELP),
    output: str = typer.Option(..., "-o", "--output", help="Output folder."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Choose pit lap(s) and compounds: optimal stints per length, then the split minimising race time."""
    tls = tls_files(scheduler, tls_ca, tls_cert, tls_key)
    from .. import params as P
    from ..batch.cluster import require_batch
    from ..race import RaceOptions, limits
    from ..race.stint_search import SearchSettings

    require_batch()
    from ..race.strategy_run import STRATEGY_FILES, run_strategy, write_strategy

    max_stops = limits.max_stops(max_stops, limits.race_laps(race_laps))
    chosen = list(range(1, race_laps + 1)) if lengths == "all" else parse_laps(lengths, "--lengths")
    if chosen is not None:
        limits.stint_lengths(race_laps, chosen)
    guard([params_, car, *(compound or [])], folders={"-o": (output, STRATEGY_FILES)})
    pf = P.load(params_, trust_terms=trust_terms)
    opts = RaceOptions(laps=1, ds=grid, tread0=tread0, carcass0=carcass0, wear=True, wear_scale=wear_scale,
                       car=_race_car(pf, car))
    t0 = time.perf_counter()
    with err_console.status("starting the workers…") as status:
        def tick(p: dict) -> None:
            st, last = p["status"], p["last"]
            best = "" if st["best"] is None or st["best_upper_s"] == float("inf") else \
                f"; best so far {st['best_upper_s']:.2f} s"
            status.update(f"[bold]stints[/bold]: {p['solved']} solved, {p['running']} running "
                          f"(last: {last.laps} laps on {last.compound}, {last.seconds:.0f} s){best}, "
                          f"{time.perf_counter() - t0:.0f} s")

        result = run_strategy(pf, race_laps, compound or ["supersoft", "medium"], pit_loss, options=opts,
                              max_stops=max_stops, two_compounds=two_compounds, lengths=chosen,
                              settings=SearchSettings(tolerance=tolerance), scheduler=scheduler, workers=workers,
                              progress=tick, tls=tls)
    write_strategy(result, output)
    show.strategy(console, result.to_dict(), output)
