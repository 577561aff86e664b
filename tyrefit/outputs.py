"""Writing outputs safely: atomically, never over an input, never into a folder that a typo made.

Every file tyrefit writes goes through :func:`atomic_open` (or its shorthands
:func:`atomic_write_text` and :func:`atomic_write_bytes`): the data goes to a
temporary file in the target's folder, is flushed to disk, and is renamed over
the target in one step, so a reader sees the old file or the new one, never a
part of either.

The rules for paths:

* A **file output** (``-o params.yaml``, ``--json out.json``, ``--report r.html``)
  must lie in a folder that exists; a missing parent is an error that names it,
  so that a typo does not silently make a new tree.
* A **folder output** (``--plot DIR``, ``-o DIR`` of ``race``/``strategy``) is
  created, parents included.
* No output may resolve to a file that the same command reads
  (:func:`check_outputs`); symlinks and hard links are seen through.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path
from typing import IO, Any, Iterable, Iterator

from .exceptions import OutputError

__all__ = ["atomic_open", "atomic_write_bytes", "atomic_write_text", "check_outputs", "output_folder",
           "check_file_output", "jsonable", "json_text"]

PathLike = str | os.PathLike


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _can_create_in(folder: Path) -> bool:
    """Whether a file can be created in ``folder`` (tried, since permissions, read-only mounts and
    pseudo file systems all decide, and root passes every permission check)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".tyrefit-probe-", dir=folder)
    except OSError:
        return False
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return True


def _parent_problem(path: Path) -> str | None:
    """Why the folder of ``path`` cannot take a new file, or None."""
    parent = path.parent if str(path.parent) else Path(".")
    if parent.is_dir():
        return None if _can_create_in(parent) else f"its folder {str(parent)!r} is not writable"
    for anc in [parent, *parent.parents]:
        if anc.exists() and not anc.is_dir():
            return f"{str(anc)!r} is a file, not a folder"
        if anc.is_dir():
            break
    return f"its folder {str(parent)!r} does not exist (create it first, e.g. mkdir -p {parent})"


def check_file_output(path: PathLike, option: str = "output") -> Path:
    """``path`` as a :class:`Path` if a file can be written there, else :class:`OutputError`."""
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputError(f"{option} {str(path)!r}: give a file name")
    if p.is_dir():
        raise OutputError(f"{option} {str(p)!r} is a folder; give a file name that is not a folder, or move the "
                          "folder away")
    why = _parent_problem(p)
    if why:
        raise OutputError(f"{option} {str(p)!r} cannot be written: {why}")
    if p.exists() and not (p.stat().st_mode & 0o222):
        raise OutputError(f"{option} {str(p)!r} exists and is read-only; choose another name or make it writable")
    return p


def output_folder(path: PathLike, option: str = "output folder") -> Path:
    """Create the folder ``path`` (with its parents) if needed; :class:`OutputError` if it cannot be."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{option} {str(p)!r} is a file, not a folder; give a folder name")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {str(p)!r} cannot be created: {_why(exc)}") from None
    if not _can_create_in(p):
        raise OutputError(f"{option} {str(p)!r} is not writable")
    return p


def _identity(path: Path) -> tuple[str, tuple[int, int] | None]:
    try:
        st = path.stat()
        ident = (st.st_dev, st.st_ino)
    except OSError:
        ident = None
    return os.path.realpath(path), ident


def check_outputs(inputs: Iterable[PathLike | None], files: dict[str, PathLike | None] | None = None,
                  folders: dict[str, tuple[PathLike | None, Iterable[str]]] | None = None) -> None:
    """Refuse, before any work is done, outputs that would overwrite an input or cannot be written.

    ``inputs``: the files the command reads (None entries are skipped). ``files``:
    option name -> file output. ``folders``: option name -> (folder, names of the
    files written inside it). Folders are not created here.
    """
    read = {}
    for src in inputs:
        if src is None:
            continue
        real, ident = _identity(Path(src))
        read[real] = src
        if ident is not None:
            read[ident] = src
    targets: list[tuple[str, Path]] = []
    for option, path in (files or {}).items():
        if path is not None:
            targets.append((option, check_file_output(path, option)))
    for option, (folder, names) in (folders or {}).items():
        if folder is None:
            continue
        f = Path(folder)
        if f.is_symlink() and not f.exists():
            raise OutputError(f"{option} {str(f)!r} is a symbolic link that leads to no folder (a loop or a dangling "
                              "link); give a real folder")
        if f.exists() and not f.is_dir():
            raise OutputError(f"{option} {str(f)!r} is a file, not a folder; give a folder name")
        for n in names:
            if (f / n).is_dir():
                raise OutputError(f"{option} {str(f)!r}: {str(f / n)!r} is a folder where tyrefit writes its file "
                                  f"{n}; move that folder away, or give another {option} folder")
        targets.extend((option, f / n) for n in names)
    for option, target in targets:
        real, ident = _identity(target)
        src = read.get(real) or (read.get(ident) if ident is not None else None)
        if src is not None:
            raise OutputError(f"{option} {str(target)!r} is the input file {str(src)!r}; tyrefit never writes "
                              "over an input: choose another output name")


@contextlib.contextmanager
def atomic_open(path: PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success, fsync it and rename it to ``path``.

    The folder of ``path`` must exist. Text mode writes UTF-8 with untranslated newlines.
    """
    path = check_file_output(path, "output")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    except OSError as exc:
        raise OutputError(f"output {str(path)!r} cannot be written: {_why(exc)}") from None
    try:
        kwargs = {"newline": "", "encoding": "utf-8"} if "b" not in mode else {}
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual permissions
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS, errno.EISDIR):
            raise OutputError(f"output {str(path)!r} cannot be written: {_why(exc)}; the old file is unchanged") \
                from None
        raise
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_open`)."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: PathLike, text: str) -> None:
    """Write ``text`` as UTF-8 to ``path`` atomically (see :func:`atomic_open`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def jsonable(obj):
    """``obj`` with numpy scalars as Python numbers, tuples as lists, keys as strings and NaN/inf as None."""
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def json_text(obj, indent: int | None = 1) -> str:
    """Strict JSON text of a result's ``to_dict()`` (NaN and inf written as null)."""
    import json

    return json.dumps(jsonable(obj), indent=indent)
