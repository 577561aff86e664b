"""The batch results table as the trend reads it: read (:func:`read_table`) and checked (:func:`check_table`).

A table is what ``tyrefit batch`` wrote, or one edited or assembled by hand: the checks refuse what
no batch writes (a text cell among the numbers, a parameter outside its bounds, a standard error
that is negative, zero or infinite, a missing column) with the row and column, and turn what a
run should go on with into counted warnings (a duplicated row is counted once, a date that is no
date leaves the recording order as the time axis, a fit without a standard error is left out).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..exceptions import TyrefitError
from ..extras import require
from ..io.schema import CORNERS
from .task import PARAMETERS

__all__ = ["read_table", "check_table", "parse_dates", "REQUIRED"]

#: the columns a results table must have
REQUIRED = ("path", "corner", "status", *(c for p in PARAMETERS for c in (p, f"{p}_stderr")))
_SHOWN = 3


def read_table(path: str | Path) -> pd.DataFrame:
    """A batch results table (``results.parquet`` or ``results.csv``); TyrefitError when it is not one."""
    p = Path(path)
    if p.is_dir():
        raise TyrefitError(f"{str(p)!r} is a folder, not a results table; give the results.parquet that tyrefit "
                           f"batch wrote into it, e.g. {p / 'results.parquet'}")
    if not p.is_file():
        raise TyrefitError(f"{str(p)!r} does not exist (give the results.parquet that tyrefit batch wrote)")
    if p.suffix.lower() != ".csv":
        require("batch", "pyarrow", what="reading a parquet results table (or give its results.csv)")
    try:
        df = pd.read_csv(p) if p.suffix.lower() == ".csv" else pd.read_parquet(p, engine="pyarrow")
    except (OSError, ValueError) as exc:  # pyarrow's errors are ValueError/OSError subclasses
        raise TyrefitError(f"{str(p)!r} cannot be read as a results table: {exc}") from None
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise TyrefitError(f"{str(p)!r} is not a tyrefit batch results table (no column {', '.join(missing)})")
    return df


def _bounds() -> dict[str, tuple[float, float]]:
    from ..model import ThermalModel

    declared = ThermalModel().default_parameters()
    return {name: tuple(declared[name].bounds) for name in PARAMETERS}


def _where(df: pd.DataFrame, i: int) -> str:
    """Row ``i`` (a position in ``df``) by its row number in the table, its recording and its corner."""
    row = df.iloc[i]
    rec = row["recording"] if "recording" in df.columns and pd.notna(row["recording"]) else row["path"]
    return f"row {df.index[i] + 1} ({rec}, {row['corner']})"


def _numbers(df: pd.DataFrame, column: str) -> np.ndarray:
    """The column as floats; TyrefitError naming the first cell that holds something else."""
    raw = df[column]
    values = pd.to_numeric(raw, errors="coerce")
    bad = values.isna() & raw.notna()
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        text = str(raw.iloc[i])
        raise TyrefitError(f"results table {_where(df, i)}: {column} holds {text[:40]!r}, not a number; "
                           "the table is damaged: rerun tyrefit batch into a new folder")
    return values.to_numpy(dtype=float)


def check_table(table: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The fitted rows of ``table``, checked (module doc): (rows with numeric parameters, warnings)."""
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise TyrefitError(f"the results table has no column {', '.join(missing)}: it is not a tyrefit batch table "
                           "(tyrefit batch writes each parameter with its standard error, e.g. p1, p1_stderr)")
    warnings: list[str] = []
    df = table.reset_index(drop=True)
    ok = df[(df["status"] == "ok") & df["corner"].notna()]
    corners = ok["corner"].astype(str)
    odd = ~corners.isin(CORNERS)
    if odd.any():
        i = int(np.flatnonzero(odd.to_numpy())[0])
        raise TyrefitError(f"results table {_where(ok, i)}: corner {corners.iloc[i][:20]!r} is not one of "
                           f"{', '.join(CORNERS)}")
    ok = ok.assign(corner=corners)
    dup = ok.duplicated(subset=["path", "corner"], keep="last")
    if dup.any():
        first = ok[dup].iloc[0]
        warnings.append(f"{int(dup.sum())} row(s) repeat a recording and corner already in the table (e.g. "
                        f"{first['path']} {first['corner']}); each recording is counted once (its last row)")
        ok = ok[~dup]
    bounds = _bounds()
    columns = {}
    for name in PARAMETERS:
        x, s = _numbers(ok, name), _numbers(ok, f"{name}_stderr")
        lo, hi = bounds[name]
        for values, column, good, why in (
                (x, name, lambda v: np.isnan(v) | ((v >= lo) & (v <= hi)), f"outside the bounds of {name}, "
                 f"[{lo:g}, {hi:g}]"),
                (s, f"{name}_stderr", lambda v: np.isnan(v) | (np.isfinite(v) & (v > 0)),
                 "not a standard error (a fit reports a finite number above 0, or none)")):
            bad = ~good(values)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise TyrefitError(f"results table {_where(ok, i)}: {column} = {values[i]:g} is {why}; the table is "
                                   "damaged: rerun tyrefit batch into a new folder")
        no_se = np.isfinite(x) & np.isnan(s)
        if no_se.any():
            warnings.append(f"{name}: {int(no_se.sum())} fit(s) without a standard error (a parameter at a bound) left "
                            "out of its series")
        columns[name], columns[f"{name}_stderr"] = x, s
    ok = ok.assign(**columns)
    if "date" in ok.columns:
        given = ok["date"].notna()
        when = parse_dates(ok["date"])
        bad = given & when.isna()
        if bad.any():
            shown = ", ".join(repr(str(v)[:30]) for v in list(dict.fromkeys(ok.loc[bad, "date"]))[:_SHOWN])
            warnings.append(f"{int(bad.sum())} row(s) have a date that is not a date ({shown}); the drift is tested "
                            "against the recording order")
    return ok.reset_index(drop=True), warnings


def parse_dates(column: pd.Series) -> pd.Series:
    """The dates of ``column`` (each in its own format), NaT where a cell is none."""
    return pd.to_datetime(column.astype(str), errors="coerce", utc=True, format="mixed")
