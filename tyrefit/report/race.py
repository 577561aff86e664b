"""Figures of a race in the style of the paper's Figs. 6-9, and of a strategy search (matplotlib, Agg-safe).

They read the public fields of the race's results (a ``RaceSolution``, the stint curves and tables of a
strategy search); this module imports nothing from :mod:`tyrefit.race`, which lies above the report layer."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..io.schema import CORNERS

__all__ = ["race_figures", "temperature_figure", "lap_time_figure", "speed_figure", "wear_figure", "strategy_figure"]


def temperature_figure(sol) -> Figure:
    """Tread and carcass temperature of every corner over the race, the grip window shaded (Figs. 6, 8)."""
    g = sol.model.compound.grip
    fig = Figure(figsize=(13, 6.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
    km = sol.s / 1000.0
    for ax, c in zip(axes, CORNERS):
        ax.axhspan(g.t_lo, g.t_hi, color="tab:green", alpha=0.15, label=f"grip window {g.t_lo:g}-{g.t_hi:g} °C")
        ax.plot(km, sol.state(f"tread_{c}"), lw=0.6, color="tab:red", label="tread")
        ax.plot(km, sol.state(f"carcass_{c}"), lw=1.4, color="tab:blue", label="carcass")
        for k in range(1, sol.grid.laps):
            ax.axvline(k * sol.grid.track.length / 1000.0, color="0.8", lw=0.5)
        ax.set_title(c)
        ax.set_ylabel("temperature [°C]")
    for ax in axes[2:]:
        ax.set_xlabel("race distance [km]")
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"{sol.grid.laps} laps, {sol.model.compound.name}, "
                 f"{'wear x' + format(sol.model.wear_scale, 'g') if sol.model.wear else 'no wear'}")
    return fig


def lap_time_figure(sol) -> Figure:
    """Lap times and their delta to the fastest lap (the orange curve of Fig. 6, Fig. 9)."""
    lt = sol.lap_times
    laps = np.arange(1, lt.size + 1)
    fig = Figure(figsize=(8, 4), layout="constrained")
    ax = fig.subplots()
    ax.plot(laps, lt, "o-", color="tab:blue", label="lap time")
    ax.set(xlabel="lap", ylabel="lap time [s]")
    ax2 = ax.twinx()
    ax2.plot(laps, lt - lt.min(), "s--", color="tab:orange", label="delta to fastest")
    ax2.set_ylabel("delta to the fastest lap [s]")
    ax.set_xticks(laps)
    fig.legend(loc="upper center", ncols=2, fontsize=8)
    return fig


def speed_figure(sol, laps: list[int] | None = None) -> Figure:
    """Speed over the lap for some laps (Fig. 7 style); default first, fastest and last."""
    lt = sol.lap_times
    if laps is None:
        laps = sorted({1, int(np.argmin(lt)) + 1, sol.grid.laps})
    fig = Figure(figsize=(13, 4.5), layout="constrained")
    ax = fig.subplots()
    for k in laps:
        sl = sol.lap_slice(k)
        ax.plot(sol.grid.distance[sl] if k < sol.grid.laps else sol.s[sl] - (k - 1) * sol.grid.track.length,
                sol.speed[sl] * 3.6, lw=0.9, label=f"lap {k}: {lt[k - 1]:.3f} s")
    ax.set(xlabel="distance into the lap [m]", ylabel="speed [km/h]")
    ax.legend(fontsize=8)
    return fig


def wear_figure(sol) -> Figure:
    """Wear and grip factor of every corner over the race (Fig. 9)."""
    fig = Figure(figsize=(13, 4.5), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    km = sol.s / 1000.0
    for i, c in enumerate(CORNERS):
        if sol.model.wear:
            ax1.plot(km, sol.state(f"wear_{c}"), label=c)
        ax2.plot(km, sol.wheels["grip"][i], lw=0.5, label=c)
    ax1.set(xlabel="race distance [km]", ylabel="wear [mm]", title="wear" + ("" if sol.model.wear else " (off)"))
    ax2.set(xlabel="race distance [km]", ylabel="grip factor [-]", title="grip factor mu(T, w)")
    if sol.model.wear:
        ax1.legend(fontsize=8)
    else:
        ax1.text(0.5, 0.5, "wear switched off", transform=ax1.transAxes, ha="center")
    ax2.legend(fontsize=8)
    return fig


def race_figures(sol) -> dict[str, Figure]:
    """Every race figure of a ``RaceSolution``, by the name of its file."""
    return {"temperatures": temperature_figure(sol), "lap_times": lap_time_figure(sol),
            "speed": speed_figure(sol), "wear": wear_figure(sol)}


def strategy_figure(curves, one_stop, pit_loss: float, sensitivity=None) -> Figure:
    """Stint time curves (mean lap time vs stint length), one-stop race time vs pit lap, pit-loss sensitivity.

    ``curves``: stint curve per compound (``lengths``, ``mean_lap()``); ``one_stop``: per compound, the
    one-stop table (columns ``pit_lap``, ``race_time_s``), empty for a one-lap race; ``sensitivity``: the
    pit-loss table (``pit_loss_s`` and ``best_<n>_stop_s`` columns) or None."""
    n = 3 if sensitivity is not None else 2
    fig = Figure(figsize=(5 * n, 4), layout="constrained")
    axes = fig.subplots(1, n)
    for name, c in curves.items():
        axes[0].plot(c.lengths, c.mean_lap(), "o-", label=name)
        t = one_stop.get(name)
        if t is not None and len(t):
            axes[1].plot(t["pit_lap"], t["race_time_s"], "o-", label=f"{name}, one stop")
    axes[0].set(xlabel="stint length [laps]", ylabel="mean lap time of the stint [s]", title="stint curves")
    axes[1].set(xlabel="pit after lap", ylabel="race time [s]", title=f"one stop, pit loss {pit_loss:g} s")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    if sensitivity is not None:
        ax = axes[2]
        for col in [c for c in sensitivity.columns if c.startswith("best_") and c.endswith("_stop_s")]:
            ax.plot(sensitivity["pit_loss_s"], sensitivity[col], "o-", label=col[5:-2].replace("_", " "))
        ax.set(xlabel="pit loss [s]", ylabel="race time [s]", title="sensitivity to the pit loss")
        ax.legend(fontsize=8)
    return fig
