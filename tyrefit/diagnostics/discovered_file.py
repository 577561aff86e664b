"""Where a discovery writes its term: never over an existing ``discovered.py``.

A parameter file fitted with a discovered term pins that file by its sha256 (``tyrefit fit --add
DIR/discovered.py:DiscoveredFL``); replacing it would make the parameter file unloadable and lose
the term it was fitted with.  So an existing ``discovered.py`` is kept and the new term goes to the
next free ``discovered-N.py``; :func:`term_file` says so, naming the parameter files in the folder
and its parent that pin the old file.
"""

from __future__ import annotations

import hashlib
from pathlib import Path, PurePath

from ..exceptions import TyrefitError
from ..yamlfile import read_yaml_file

__all__ = ["FILE_NAME", "MAX_SCANNED", "pinned_by", "term_file"]

#: file name of the discovered term in the output folder (the first one)
FILE_NAME = "discovered.py"
#: parameter files read per folder when looking for those that pin a term file
MAX_SCANNED = 200


def _pins(params_file: Path, target: Path, digest: str) -> bool:
    """Whether ``params_file`` is a parameter file whose model names ``target`` with hash ``digest``."""
    try:
        data = read_yaml_file(params_file, "parameter file")
    except TyrefitError:
        return False
    model = data.get("model") if isinstance(data, dict) else None
    effects = model.get("effects") if isinstance(model, dict) else None
    for entry in effects if isinstance(effects, list) else []:
        source = entry.get("source") if isinstance(entry, dict) else None
        if not isinstance(source, str) or entry.get("sha256") != digest:
            continue
        path = PurePath(source.rpartition(":")[0])
        named = path if path.is_absolute() else params_file.parent / path
        try:
            if Path(named).resolve() == target:
                return True
        except OSError:
            continue
    return False


def pinned_by(file: Path) -> list[Path]:
    """The parameter files (``*.yaml``, ``*.yml``) in ``file``'s folder and its parent that pin ``file``."""
    target = file.resolve()
    digest = hashlib.sha256(file.read_bytes()).hexdigest()
    found = []
    for folder in dict.fromkeys([target.parent, target.parent.parent]):
        candidates = sorted(p for p in folder.iterdir() if p.suffix in (".yaml", ".yml") and p.is_file())
        found.extend(p for p in candidates[:MAX_SCANNED] if _pins(p, target, digest))
    return found


def term_file(folder: Path) -> tuple[Path, str]:
    """The file a discovery writes in ``folder``, and a sentence when an existing ``discovered.py`` was kept
    ("" when there was none)."""
    first = folder / FILE_NAME
    if not first.exists():
        return first, ""
    n = 2
    while (folder / f"discovered-{n}.py").exists():
        n += 1
    path = folder / f"discovered-{n}.py"
    pins = pinned_by(first) if first.is_file() else []
    why = (f"parameter files pin it: {', '.join(str(p) for p in pins)}" if pins else
           f"no parameter file in {folder} or its parent pins it")
    return path, f"kept the existing {first} ({why}); the new term is written to {path}"
