"""The batch's inputs and its memory of past runs: path expansion, the resume key, the manifest."""

from __future__ import annotations

import glob
import hashlib
import json
from pathlib import Path

from .._version import __version__
from ..exceptions import OutputError, TyrefitError
from .task import TaskOptions

#: the file suffixes a folder expands to (not recursive)
TELEMETRY_SUFFIXES = (".mcap", ".csv")
MANIFEST = "manifest.json"
MANIFEST_VERSION = 1
_GLOB_CHARS = set("*?[")


def expand_inputs(specs: list[str]) -> list[Path]:
    """Files, folders (their ``*.mcap`` and ``*.csv``, not recursive) and glob patterns -> the files, in the
    order given (a folder's and a pattern's sorted by name), each once.  TyrefitError when a path does not
    exist, a pattern or folder matches nothing, or nothing is left."""
    out: list[Path] = []
    seen: set[str] = set()

    def add(p: Path) -> None:
        key = str(p.resolve())
        if key not in seen:
            seen.add(key)
            out.append(p)

    for spec in specs:
        p = Path(spec)
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in TELEMETRY_SUFFIXES)
            if not found:
                raise TyrefitError(f"folder {spec!r} holds no telemetry file (*.mcap, *.csv; subfolders are not "
                                   "searched: name them, or use a pattern like 'DIR/**/*.mcap')")
            for f in found:
                add(f)
        elif p.is_file():
            add(p)
        elif _GLOB_CHARS & set(spec):
            found = sorted(Path(f) for f in glob.glob(spec, recursive=True) if Path(f).is_file())
            if not found:
                raise TyrefitError(f"pattern {spec!r} matches no file")
            for f in found:
                add(f)
        else:
            raise TyrefitError(f"{spec!r} does not exist (give telemetry files, folders or patterns)")
    if not out:
        raise TyrefitError("no telemetry file given")
    return out


def options_key(options: TaskOptions) -> str:
    """What decides a recording's result besides its bytes: the options, a map file's content, the version."""
    doc = {"options": options.to_dict(), "tyrefit": __version__}
    cmap = options.channel_map
    if cmap and Path(cmap).is_file():
        doc["channel_map_sha256"] = hashlib.sha256(Path(cmap).read_bytes()).hexdigest()
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def load_manifest(folder: Path) -> dict:
    """The batch folder's manifest ``{path: entry}`` (empty when there is none)."""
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
    return doc["recordings"]


def manifest_text(recordings: dict) -> str:
    from ..outputs import json_text

    return json_text({"version": MANIFEST_VERSION, "tyrefit": __version__, "recordings": recordings}, indent=1)


def reusable(entry: dict | None, sha256: str, key: str) -> bool:
    """Whether a manifest entry is this recording, fitted with these options, without failure."""
    return bool(entry) and entry.get("sha256") == sha256 and entry.get("options_key") == key and \
        entry.get("status") == "ok"


def params_names(files: list[Path], shas: list[str]) -> list[str]:
    """One parameter-file name per recording: ``<file name>.params.yaml``, with the hash's first eight
    digits added where two recordings of the batch share a file name."""
    names = [f.name for f in files]
    return [f"{n}.params.yaml" if names.count(n) == 1 else f"{n}.{s[:8]}.params.yaml"
            for n, s in zip(names, shas)]
