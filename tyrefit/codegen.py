"""Generated C compiled once per machine: the compiler, the cache folder, loading, the fallback.

Every compiled piece of tyrefit -- the thermal model's simulation loops
(:mod:`tyrefit.model.compile`), the race NLP (:mod:`tyrefit.race.compiled`), the race model's node
function and the node blocks of its Hessian (:mod:`tyrefit.race.hessian`) -- goes through
:func:`cached_library`.  The caller writes its C file (CasADi's generated code and, where it loops
in C, its own driver) into a scratch folder; the file is compiled with the system C compiler into
a shared library under ``$TYREFIT_CACHE`` (default ``~/.cache/tyrefit``), named by a hash of its
text (or of a cheaper ``key`` of everything the text depends on), the CasADi version, the compiler
and its flags, so the same code is compiled once per machine.  A library is moved into the cache in
one step, so a concurrent run sees the whole library or none.  When the compiler fails, a
:class:`~tyrefit.exceptions.TyrefitWarning` says that the CasADi virtual machine is used instead.

Loading a library runs its code, so a cached library is used only when it, and the cache folders,
belong to the user and no one else can write them (:func:`check_private`); tyrefit writes its
folders and libraries that way whatever the umask.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import stat
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

from .exceptions import OutputError, TyrefitWarning

__all__ = ["DOUBLES", "LONG", "Library", "cache_dir", "cached_library", "check_private", "find_compiler",
           "load_library",
           "pointer", "warn_fallback", "warn_no_compiler", "work_arrays_c"]

#: ctypes argument types of the C drivers: ``long long`` counts and ``double*`` arrays
LONG = ctypes.c_longlong
DOUBLES = ctypes.POINTER(ctypes.c_double)


def cache_dir() -> Path:
    """The folder of compiled libraries, created if needed (:class:`OutputError` if it cannot be)."""
    env = os.environ.get("TYREFIT_CACHE")
    root = Path(env or os.path.join(os.path.expanduser("~"), ".cache", "tyrefit"))
    what = f"TYREFIT_CACHE={env}" if env else f"the cache folder {root}"
    for folder in (root, root / "kernels"):
        if folder.exists() and not folder.is_dir():
            raise OutputError(f"{what}: {folder} is a file, not a folder; point TYREFIT_CACHE at a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True, mode=0o755)
        except OSError as exc:
            raise OutputError(f"{what}: {folder} cannot be created ({exc.strerror or exc}); "
                              "point TYREFIT_CACHE at a writable folder") from None
    if not os.access(root / "kernels", os.W_OK | os.X_OK):
        raise OutputError(f"{what}: {root / 'kernels'} is not writable; point TYREFIT_CACHE at a writable folder")
    for folder in (root, root / "kernels"):
        check_private(folder, what)
    return root / "kernels"


def check_private(path: Path, what: str = "the kernel cache") -> None:
    """:class:`OutputError` unless ``path`` (a cached library or a cache folder) is owned by this user and
    writable by no one else: tyrefit runs the code of the libraries it finds there."""
    try:
        st = path.lstat()
        if stat.S_ISLNK(st.st_mode) and path.is_dir():  # a linked folder: its target is checked
            st = path.stat()
    except OSError as exc:
        raise OutputError(f"{what}: {path} cannot be read ({exc.strerror or exc})") from None
    kind = "folder" if stat.S_ISDIR(st.st_mode) else "library"
    fix = ("delete it (tyrefit compiles the library again)" if kind == "library" else
           f"run chmod go-w {path}")
    if stat.S_ISLNK(st.st_mode):
        raise OutputError(f"{what}: the cached library {path} is a symbolic link; tyrefit runs the code of cached "
                          "libraries and loads only the files it compiled: delete the link")
    if not hasattr(os, "getuid"):  # no POSIX owners and modes (Windows): nothing to check
        return
    if st.st_uid != os.getuid():
        raise OutputError(f"{what}: the cached {kind} {path} belongs to user {st.st_uid}, not to you "
                          f"({os.getuid()}); tyrefit runs the code of cached libraries, so it uses only your own: "
                          f"{'delete it' if kind == 'library' else 'point TYREFIT_CACHE at a folder of yours'}")
    sticky = stat.S_ISDIR(st.st_mode) and st.st_mode & stat.S_ISVTX  # others cannot replace what is in it
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not sticky:
        who = " and ".join(w for w, bit in (("its group", stat.S_IWGRP), ("others", stat.S_IWOTH))
                           if st.st_mode & bit)
        raise OutputError(f"{what}: the cached {kind} {path} is writable by {who} (mode "
                          f"{stat.filemode(st.st_mode)}), who could change the code tyrefit runs: {fix}, or point "
                          "TYREFIT_CACHE at a folder of yours")


def find_compiler() -> str | None:
    """The C compiler: ``$CC``, else the first of cc, gcc, clang on PATH; None without one."""
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


@dataclass(frozen=True)
class Library:
    """A compiled library in the cache (``path``), or None when the compiler failed."""

    path: Path | None
    #: seconds the compiler took; 0 when the library was in the cache
    seconds: float = 0.0


def _library_name(prefix: str, text: str, tag: str) -> str:
    return f"tyrefit_{prefix}{hashlib.sha256((text + tag).encode()).hexdigest()[:20]}.so"


def cached_library(stem: str, write_source: Callable[[Path], Path], cc: str, flags: list[str], *,
                   what: str, key: str | None = None, stacklevel: int = 2) -> Library:
    """Compile the C file that ``write_source(folder) -> path`` writes into the cache, unless it is there.

    The library is named ``tyrefit_<stem>_<hash>.so`` (``tyrefit_<hash>.so`` for an empty stem) by a
    hash of the file's text -- or, with ``key`` (a cheaper fingerprint of everything the source
    depends on), ``tyrefit_<stem>_k<hash>.so`` by a hash of ``key``, and then the source is not even
    written when the library exists.  When the compiler fails, :func:`warn_fallback` names ``what``
    (e.g. ``"the model with gcc"``) and the returned library's ``path`` is None.  ``stacklevel``: as
    for :func:`warnings.warn`, counted from the caller."""
    folder = cache_dir()
    tag = ca.__version__ + cc + " ".join(flags)
    prefix = f"{stem}_" if stem else ""
    if key is not None:
        target = folder / _library_name(prefix + "k", key, tag)
        if target.exists():
            check_private(target)
            return Library(target)
    with tempfile.TemporaryDirectory(prefix="tyrefit-cc-", dir=folder) as tmp:
        c_file = write_source(Path(tmp))
        if key is None:
            target = folder / _library_name(prefix, c_file.read_text(), tag)
        if target.exists():
            check_private(target)
            return Library(target)
        t0 = time.perf_counter()
        so_tmp = Path(tmp, f"{stem or 'kernel'}.so")
        proc = subprocess.run([cc, *flags, "-o", str(so_tmp), str(c_file), "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            warn_fallback(what, proc.stderr.strip()[:300] or f"{cc} exited with status {proc.returncode}",
                          stacklevel=stacklevel + 1)
            return Library(None)
        os.chmod(so_tmp, 0o755)
        os.replace(so_tmp, target)  # atomic: a concurrent run sees the whole library or none
        return Library(target, time.perf_counter() - t0)


def warn_fallback(what: str, why: str, *, stacklevel: int = 2) -> None:
    """Warn that compiling ``what`` failed (``why``) and the CasADi virtual machine is used instead."""
    warnings.warn(f"compiling {what} failed, using the CasADi VM instead: {why}", TyrefitWarning,
                  stacklevel=stacklevel + 1)


def warn_no_compiler(consequence: str, *, stacklevel: int = 2) -> None:
    """Warn that there is no C compiler, and what follows (e.g. which part runs in the virtual machine)."""
    warnings.warn(f"no C compiler found: {consequence}", TyrefitWarning, stacklevel=stacklevel + 1)


def load_library(path: Path, **signatures: list) -> ctypes.CDLL:
    """The library at ``path``, its C functions declared: ``name=[argument types]``, each returning an int
    (non-zero: an evaluation error)."""
    lib = ctypes.CDLL(str(path))
    for name, argtypes in signatures.items():
        fn = getattr(lib, name)
        fn.argtypes = argtypes
        fn.restype = ctypes.c_int
    return lib


def pointer(a: np.ndarray):
    """``double*`` to the data of ``a``, which must be C-contiguous float64 (a copy would not be written back)."""
    if not (a.flags["C_CONTIGUOUS"] and a.dtype == np.float64):
        raise ValueError("kernel arrays must be C-contiguous float64")
    return a.ctypes.data_as(DOUBLES)


def work_arrays_c(*functions: str) -> str:
    """C of ``tf_alloc(&arg, &res, &iw, &w)`` (0 on success) and ``tf_free(arg, res, iw, w)``: work
    arrays large enough for each of the generated CasADi ``functions``, for a driver that calls them
    (the generated code must declare ``casadi_int`` and ``casadi_real``)."""
    sizes = "".join(f"  {fn}_work(&a, &r, &i, &ww); TF_MAX_WORK\n" for fn in functions)
    return r"""
#include <stdlib.h>

static void tf_free(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w) {
  free((void*) arg); free(res); free(iw); free(w);
}

static int tf_alloc(const casadi_real*** arg, casadi_real*** res, casadi_int** iw, casadi_real** w) {
  casadi_int n_arg = 0, n_res = 0, n_iw = 0, n_w = 0, a, r, i, ww;
#define TF_MAX_WORK if (a > n_arg) n_arg = a; if (r > n_res) n_res = r; if (i > n_iw) n_iw = i; if (ww > n_w) n_w = ww;
""" + sizes + r"""#undef TF_MAX_WORK
  *arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (n_arg + 1));
  *res = (casadi_real**) malloc(sizeof(casadi_real*) * (n_res + 1));
  *iw = (casadi_int*) malloc(sizeof(casadi_int) * (n_iw + 1));
  *w = (casadi_real*) malloc(sizeof(casadi_real) * (n_w + 1));
  if (*arg && *res && *iw && *w) return 0;
  tf_free(*arg, *res, *iw, *w);
  return 1;
}
"""
