"""The batch's inputs and its memory of past runs: path expansion, the resume key, the manifest."""

from __future__ import annotations

import errno
import glob
import hashlib
import json
import os
import stat
from pathlib import Path
from typing import Iterable

from .._version import __version__
from ..exceptions import OutputError, TyrefitError
from .task import TaskOptions

#: the file suffixes a folder expands to (not recursive)
TELEMETRY_SUFFIXES = (".mcap", ".csv")
MANIFEST = "manifest.json"
MANIFEST_VERSION = 1
_GLOB_CHARS = set("*?[")


def _why_not_read(p: Path) -> str:
    """Why ``p``, an entry with a telemetry suffix, is not read as a recording."""
    if p.is_symlink():
        try:
            p.resolve(strict=True)
        except RuntimeError:
            return "a symbolic link loop"
        except OSError as exc:
            return "a symbolic link loop" if exc.errno == errno.ELOOP else "a dangling symbolic link"
    try:
        mode = p.stat().st_mode
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO), not a regular file"
    if stat.S_ISDIR(mode):
        return "a folder (subfolders are not searched: name it, or use a pattern like 'DIR/**/*.mcap')"
    return "not a regular file"


def collect_inputs(specs: list[str], own: Iterable[Path] = ()) -> tuple[list[Path], list[dict]]:
    """Files, folders (their ``*.mcap`` and ``*.csv``, not recursive) and glob patterns -> (the files, in the
    order given, a folder's and a pattern's sorted by name, each once; the entries skipped, each
    ``{"path", "why"}``).  ``own``: the batch's own outputs (its results table), never read as input.
    Skipped are entries with a telemetry suffix that are no regular file (a named pipe, a symbolic link
    loop, a dangling link, a folder) and the batch's own outputs.  TyrefitError when a path does not
    exist, a pattern or folder matches nothing, or nothing is left."""
    out: list[Path] = []
    seen: set[str] = set()
    skipped: dict[str, str] = {}
    mine = {os.path.realpath(o) for o in own}

    def add(p: Path) -> None:
        if not p.is_file():
            skipped.setdefault(str(p), _why_not_read(p))
            return
        key = os.path.realpath(p)
        if key in mine:
            skipped.setdefault(str(p), "the batch's own results table (in the -o folder), not a recording")
        elif key not in seen:
            seen.add(key)
            out.append(p)

    for spec in specs:
        p = Path(spec)
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.suffix.lower() in TELEMETRY_SUFFIXES)
            if not found:
                raise TyrefitError(f"folder {spec!r} holds no telemetry file (*.mcap, *.csv; subfolders are not "
                                   "searched: name them, or use a pattern like 'DIR/**/*.mcap')")
            for f in found:
                add(f)
        elif p.is_file() or p.is_symlink() or p.exists():
            add(p)
        elif _GLOB_CHARS & set(spec):
            found = sorted(Path(f) for f in glob.glob(spec, recursive=True)
                           if Path(f).suffix.lower() in TELEMETRY_SUFFIXES or Path(f).is_file())
            if not found:
                raise TyrefitError(f"pattern {spec!r} matches no file")
            for f in found:
                add(f)
        else:
            raise TyrefitError(f"{spec!r} does not exist (give telemetry files, folders or patterns)")
    if not out:
        why = "; ".join(f"{k}: {v}" for k, v in list(skipped.items())[:3])
        raise TyrefitError("no telemetry file given" + (f" (skipped {len(skipped)}: {why})" if skipped else ""))
    return out, [{"path": k, "why": v} for k, v in skipped.items()]


def expand_inputs(specs: list[str]) -> list[Path]:
    """The files of :func:`collect_inputs` (without the entries it skipped)."""
    return collect_inputs(specs)[0]


def options_key(options: TaskOptions) -> str:
    """What decides a recording's result besides its bytes: the options, a map file's content, the version."""
    doc = {"options": options.to_dict(), "tyrefit": __version__}
    cmap = options.channel_map
    if cmap and Path(cmap).is_file():
        doc["channel_map_sha256"] = hashlib.sha256(Path(cmap).read_bytes()).hexdigest()
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def load_manifest(folder: Path) -> dict:
    """The batch folder's manifest ``{path: entry}`` (empty when there is none); each entry checked."""
    path = folder / MANIFEST
    if not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise OutputError(f"{path}: the batch manifest cannot be read ({exc}); delete it to start the batch "
                          "afresh") from None
    if not isinstance(doc, dict) or doc.get("version") != MANIFEST_VERSION or not isinstance(
            doc.get("recordings"), dict):
        raise OutputError(f"{path} is not a tyrefit batch manifest (version {MANIFEST_VERSION}); delete it or "
                          "choose another -o folder")
    for name, entry in doc["recordings"].items():
        why = _entry_problem(entry)
        if why:
            raise OutputError(f"{path}: the entry of {name[:200]!r} is damaged ({why}); delete the manifest to start "
                              "the batch afresh, or remove that entry")
    return doc["recordings"]


def _entry_problem(entry) -> str | None:
    """What is wrong with a manifest entry, or None."""
    if not isinstance(entry, dict):
        return f"a {type(entry).__name__}, not a mapping"
    for key in ("sha256", "options_key", "status"):
        if not isinstance(entry.get(key), str):
            return f"{key} is not a text"
    rows = entry.get("rows")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return f"rows is a {type(rows).__name__}, not a list of rows"
    return None


def manifest_text(recordings: dict) -> str:
    from ..outputs import json_text

    return json_text({"version": MANIFEST_VERSION, "tyrefit": __version__, "recordings": recordings}, indent=1)


def reusable(entry: dict | None, sha256: str, key: str, params_file: Path | None = None) -> bool:
    """Whether a manifest entry is this recording, fitted with these options, without failure (and, given
    ``params_file``, its parameter file is still there)."""
    return bool(entry) and entry.get("sha256") == sha256 and entry.get("options_key") == key and \
        entry.get("status") == "ok" and (params_file is None or params_file.is_file())


def params_names(files: list[Path], shas: list[str]) -> list[str]:
    """One parameter-file name per recording: ``<file name>.params.yaml``, with the hash's first eight
    digits added where two recordings of the batch share a file name."""
    names = [f.name for f in files]
    return [f"{n}.params.yaml" if names.count(n) == 1 else f"{n}.{s[:8]}.params.yaml"
            for n, s in zip(names, shas)]
