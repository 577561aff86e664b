"""Loading a user's own term or sensor from a Python file, from the bytes whose hash was checked.

A user term is code: :func:`resolve` runs it.  It reads the file once, hashes those bytes, refuses
them when they do not match the hash a parameter file recorded, and compiles and runs exactly those
bytes.  Python's import system is not used: no ``__pycache__`` lookup (a planted "unchecked
hash-based" .pyc would run instead of the source), no second read of the file (a file swapped
between the check and the import would run the other code), no bytecode written.

:func:`contained` is the rule for a term a parameter file names: its path is relative, has no
``..`` and resolves (symbolic links followed) to the parameter file's folder or a folder below.
"""

from __future__ import annotations

import hashlib
import sys
import types
from pathlib import Path, PurePath

from ..exceptions import ModelError, UntrustedCodeError
from ..yamlfile import read_small_file
from .sensor import Sensor
from .terms import Term

__all__ = ["MAX_TERM_FILE_BYTES", "contained", "file_sha256", "resolve"]

#: the largest user-term file read [bytes]; a term class is a few kB
MAX_TERM_FILE_BYTES = 4 * 1024 * 1024


def file_sha256(path: str | Path) -> str:
    """The sha256 of a user term's file (recorded in parameter files that use the term)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def contained(relative: str, base: str | Path, where: str) -> Path:
    """The file ``relative`` names inside ``base`` (the parameter file's folder).

    :class:`~tyrefit.exceptions.UntrustedCodeError` when the path is absolute, has a ``..``
    part, or leads (through a symbolic link) out of ``base``: a parameter file runs code only
    from its own folder or below it.
    """
    pure = PurePath(relative)
    fix = ("put the term file in the parameter file's folder (or a folder below it) and give its path "
           "relative to that folder, then refit")
    if pure.is_absolute() or pure.anchor:
        raise UntrustedCodeError(f"{where}: user term file {relative!r} is an absolute path; a parameter file "
                                 f"loads terms only from its own folder or below: {fix}")
    if ".." in pure.parts:
        raise UntrustedCodeError(f"{where}: user term file {relative!r} leaves the parameter file's folder "
                                 f"(it has '..'); a parameter file loads terms only from its own folder or "
                                 f"below: {fix}")
    root = Path(base).resolve()
    file = (root / pure).resolve()
    if not file.is_relative_to(root):
        raise UntrustedCodeError(f"{where}: user term file {relative!r} is a link to {str(file)!r}, outside "
                                 f"the parameter file's folder {str(root)!r}; a parameter file loads terms only "
                                 f"from its own folder or below: {fix}")
    return root / pure


def _module(source: bytes, file: Path, name: str) -> types.ModuleType:
    """A module made by compiling and running ``source`` (the checked bytes) under ``name``."""
    if name in sys.modules:
        return sys.modules[name]
    try:
        code = compile(source, str(file), "exec", dont_inherit=True)
    except (SyntaxError, ValueError) as exc:
        raise ModelError(f"importing {file}: {type(exc).__name__}: {exc}") from None
    module = types.ModuleType(name)
    module.__file__ = str(file)
    sys.modules[name] = module
    try:
        exec(code, module.__dict__)  # noqa: S102 - the user's own, hash-checked term file
    except Exception as exc:  # the user's file failed to run: say where
        del sys.modules[name]
        raise ModelError(f"importing {file}: {type(exc).__name__}: {exc}") from exc
    return module


def resolve(spec: str, *, base: str | Path | None = None, sha256: str | None = None) -> Term | Sensor:
    """Load a user's term or sensor from ``path/to/file.py:Name`` (a class or an instance).

    This runs the file's code. ``base``: the folder a relative path is taken from
    (default: the current folder). ``sha256``: the file's expected hash; a file
    that does not match is refused before it runs, and the bytes that were hashed
    are the bytes that run.
    """
    path, _, attr = spec.rpartition(":")
    if not path or not attr:
        raise ModelError(f"a user term is given as path/to/file.py:Name, got {spec!r}")
    file = Path(path) if base is None or Path(path).is_absolute() else Path(base) / path
    source = read_small_file(file, "user term file", ModelError, MAX_TERM_FILE_BYTES)
    digest = hashlib.sha256(source).hexdigest()
    if sha256 is not None and digest != sha256:
        raise ModelError(f"user term file {str(file)} has changed: its sha256 is {digest[:16]}…, the parameter "
                         f"file recorded {str(sha256)[:16]}…; refit with the new file, or restore the old one")
    module = _module(source, file, f"tyrefit_user_{digest[:24]}")
    obj = getattr(module, attr, None)
    if obj is None:
        raise ModelError(f"{file} has no {attr!r}; it defines: "
                         + ", ".join(n for n in dir(module) if not n.startswith("_")))
    if isinstance(obj, type):
        try:
            obj = obj()
        except Exception as exc:  # the user's constructor failed: say which
            raise ModelError(f"{spec}: creating {attr}() failed: {type(exc).__name__}: {exc}") from exc
    if not isinstance(obj, (Term, Sensor)):
        raise ModelError(f"{spec} is a {type(obj).__name__}, not a tyrefit Term or Sensor")
    obj.source = spec  # type: ignore[attr-defined]
    obj.source_file = str(file.resolve())  # type: ignore[attr-defined]
    obj.source_sha256 = digest  # type: ignore[attr-defined]
    return obj
