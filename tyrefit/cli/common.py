"""What the commands share: option parsing, output guards, loading with warnings, progress bars."""

from __future__ import annotations

from typing import Optional

from ..exceptions import TyrefitError
from ..io.schema import CORNERS
from .app import err_console

#: the most laps a lap range may name (a season of stints, far below what would exhaust memory)
MAX_LAPS = 10_000
TRUST_HELP = "Allow the user terms (Python code) that the parameter file names to run."
#: help of --tls-ca, --tls-cert, --tls-key (batch, strategy)
TLS_HELP = {"ca": "With --scheduler tls://HOST:PORT: the certificate authority's PEM file (docs/scale.md).",
            "cert": "With --scheduler tls://…: this client's certificate (PEM).",
            "key": "With --scheduler tls://…: this client's key (PEM; omit if the certificate file holds it)."}


def tls_files(scheduler: Optional[str], ca: Optional[str], cert: Optional[str], key: Optional[str]):
    """The certificates of ``--tls-ca/--tls-cert/--tls-key`` (None without them), checked to exist and to fit
    ``--scheduler``."""
    from ..batch.cluster import TlsFiles, check_tls

    tls = TlsFiles.from_options(ca, cert, key)
    check_tls(scheduler, tls)
    return tls


def parse_laps(text: Optional[str], option: str = "--laps") -> Optional[list[int]]:
    """'2-6' -> [2..6] (both ends), '1,3,5-7' -> [1, 3, 5, 6, 7]."""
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
    """['p2=0', 'p3=300,p1=0.7'] -> {'p2': 0.0, 'p3': 300.0, 'p1': 0.7}."""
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
    if not text:
        return None
    corners = [c.strip().upper() for c in text.split(",") if c.strip()]
    bad = [c for c in corners if c not in CORNERS]
    if bad:
        raise TyrefitError(f"--corners: unknown corner(s) {', '.join(bad)}; use {', '.join(CORNERS)}")
    return corners


def build_model(add: Optional[list[str]], tel):
    """The baseline model plus --add effects (library names or path.py:Name), configured for ``tel``."""
    from ..model import ThermalModel
    from ..model import effects as fx
    from ..model.data import DataContext

    data = DataContext.of(tel)
    extra = [fx.get(spec).configure(data) for spec in add or []]
    return ThermalModel().add(*extra) if extra else ThermalModel()


def code_files(specs: Optional[list[str]]) -> list[str]:
    """The Python files named by ``file.py:Name`` specs (inputs too: never written over)."""
    return [s.rpartition(":")[0] for s in specs or [] if ":" in s]


def guard(inputs: list[Optional[str]], files: Optional[dict] = None, folders: Optional[dict] = None) -> None:
    """Refuse outputs that would overwrite an input or cannot be written, before any work."""
    from ..outputs import check_outputs

    check_outputs(inputs, files, folders)


def per_corner(prefix: str) -> list[str]:
    """The plot file names a ``--plot`` folder receives: ``<prefix>_<corner>.png``."""
    return [f"{prefix}_{c}.png" for c in CORNERS]


def save_plots(figures: dict, folder: str) -> None:
    from ..outputs import output_folder
    from ..report.plots import save

    out = output_folder(folder, "--plot")
    for name, fig in figures.items():
        save(fig, out / name)


def load_all(files: list[str], map_: Optional[str], *, derived: bool = False):
    """Load every file, printing its loading warnings; ``derived``: the wheel inputs are to be derived
    (only speed and the tread readings are required)."""
    from ..io import load
    from ..io.schema import DERIVE_INPUTS, MODEL_INPUTS
    from .app import print_warnings

    tels = []
    for f in files:
        tel = load(f, map_, inputs=DERIVE_INPUTS if derived else MODEL_INPUTS)
        print_warnings([f"{f}: {w}" for w in tel.meta.warnings])
        tels.append(tel)
    return tels


def progress(total: int, description: str):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("[progress.description]{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                    console=err_console, transient=True)


def write_json(path: str, doc: dict, what: str) -> None:
    """Write a result's ``to_dict()`` as JSON, atomically, and say so."""
    from ..outputs import atomic_write_text, json_text
    from .app import console

    atomic_write_text(path, json_text(doc))
    console.print(f"{what} written to {path}", highlight=False)
