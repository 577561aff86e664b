"""The compile-and-cache helper every compiled piece goes through: cache folder checks, one compile
per source, the fallback when the compiler fails, loading, and the shared work arrays of C drivers."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from tyrefit import codegen
from tyrefit.exceptions import OutputError, TyrefitWarning

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")

#: a CasADi function and a driver that sums it over n points through the shared work arrays
_DRIVER = codegen.work_arrays_c("sq") + r"""
int tf_sum(long long n, const double* x, double* out) {
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w;
  long long k; int flag = 0; double y;
  if (tf_alloc(&arg, &res, &iw, &w)) return 1;
  *out = 0.0;
  for (k = 0; k < n; ++k) {
    arg[0] = x + k; res[0] = &y;
    flag |= sq(arg, res, iw, w, 0);
    *out += y;
  }
  tf_free(arg, res, iw, w);
  return flag;
}
"""


def _writer(calls: list):
    def write(tmp: Path) -> Path:
        calls.append(tmp)
        x = ca.SX.sym("x")
        gen = ca.CodeGenerator("sq.c", {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"})
        gen.add(ca.Function("sq", [x], [x * x + 1.0]))
        gen.generate(str(tmp) + "/")
        c_file = tmp / "sq.c"
        c_file.write_text(c_file.read_text() + _DRIVER)
        return c_file
    return write


def test_a_library_is_compiled_once_loaded_and_called(monkeypatch, tmp_path):
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path))
    cc = codegen.find_compiler()
    calls: list = []
    first = codegen.cached_library("sq", _writer(calls), cc, ["-O0", "-fPIC", "-shared"], what="sq")
    assert first.path is not None and first.path.parent == tmp_path / "kernels" and first.seconds > 0.0
    assert first.path.name.startswith("tyrefit_sq_") and first.path.suffix == ".so"

    def no_compiler(*args, **kwargs):
        raise AssertionError("the compiler was run although the library is cached")

    monkeypatch.setattr(codegen, "subprocess", type("NoCompiler", (), {"run": staticmethod(no_compiler)}))
    again = codegen.cached_library("sq", _writer(calls), cc, ["-O0", "-fPIC", "-shared"], what="sq")
    assert again == codegen.Library(first.path, 0.0) and len(calls) == 2  # the source hashed again, not compiled
    monkeypatch.setattr(codegen, "subprocess", subprocess)
    keyed = codegen.cached_library("sq", _writer(calls), cc, ["-O0", "-fPIC", "-shared"], what="sq", key="sq v1")
    assert keyed.path.name.startswith("tyrefit_sq_k") and len(calls) == 3
    monkeypatch.setattr(codegen, "subprocess", type("NoCompiler", (), {"run": staticmethod(no_compiler)}))
    assert codegen.cached_library("sq", _writer(calls), cc, ["-O0", "-fPIC", "-shared"], what="sq",
                                  key="sq v1").path == keyed.path
    assert len(calls) == 3  # with a key, a cached library is found without writing the source
    assert not [p for p in (tmp_path / "kernels").iterdir() if p.suffix != ".so"]  # no scratch left

    lib = codegen.load_library(first.path, tf_sum=[codegen.LONG, codegen.DOUBLES, codegen.DOUBLES])
    x = np.array([0.5, -2.0, 3.0])
    out = np.zeros(1)
    assert lib.tf_sum(3, codegen.pointer(x), codegen.pointer(out)) == 0
    assert out[0] == pytest.approx(0.25 + 4.0 + 9.0 + 3.0)
    with pytest.raises(ValueError, match="C-contiguous float64"):
        codegen.pointer(np.arange(3))


def test_a_failing_compiler_warns_and_gives_no_library(monkeypatch, tmp_path):
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path))
    with pytest.warns(TyrefitWarning, match=r"^compiling sq with false failed, using the CasADi VM instead: "
                                            r"false exited with status 1$"):
        lib = codegen.cached_library("sq", _writer([]), "false", ["-O0"], what="sq with false")
    assert lib.path is None and not list((tmp_path / "kernels").iterdir())


def test_an_unusable_cache_folder_is_an_output_error(monkeypatch, tmp_path):
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path / "file"))
    f = re.escape(str(tmp_path / "file"))
    with pytest.raises(OutputError, match=f"^TYREFIT_CACHE={f}: {f} is a file, not a folder; "
                                          "point TYREFIT_CACHE at a folder$"):
        codegen.cache_dir()
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path / "file" / "below"))
    with pytest.raises(OutputError, match="cannot be created .*; point TYREFIT_CACHE at a writable folder$"):
        codegen.cache_dir()
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path / "new"))
    assert codegen.cache_dir() == tmp_path / "new" / "kernels" and codegen.cache_dir().is_dir()


def test_the_thermal_model_falls_back_to_the_vm_when_its_compile_fails(monkeypatch, tmp_path):
    from tyrefit.exceptions import ModelError
    from tyrefit.model import ThermalModel
    from tyrefit.model.compile import compiled_kernels

    built = ThermalModel().build()
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "find_compiler", lambda: "false")  # the shell's `false`: exits 1
    with pytest.warns(TyrefitWarning, match="^compiling the model with false failed, using the CasADi VM instead: "
                                            "false exited with status 1$"):
        assert not compiled_kernels(built, None).compiled
    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    with pytest.raises(ModelError, match="^compile=True but no C compiler"):
        compiled_kernels(built, True)
    assert not compiled_kernels(built, False).compiled


def _sq_library(monkeypatch, tmp_path) -> Path:
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path))
    return codegen.cached_library("sq", _writer([]), codegen.find_compiler(), ["-O0", "-fPIC", "-shared"],
                                  what="sq").path


def test_a_library_is_written_private_whatever_the_umask(monkeypatch, tmp_path):
    old = os.umask(0o002)
    try:
        lib = _sq_library(monkeypatch, tmp_path / "c")
    finally:
        os.umask(old)
    assert lib.stat().st_mode & 0o777 == 0o755 and lib.parent.stat().st_mode & 0o777 == 0o755


@pytest.mark.parametrize("what, change, message", [
    ("library", lambda lib: lib.chmod(0o775), "the cached library {lib} is writable by its group (mode -rwxrwxr-x), "
     "who could change the code tyrefit runs: delete it (tyrefit compiles the library again), or point "
     "TYREFIT_CACHE at a folder of yours"),
    ("folder", lambda lib: lib.parent.chmod(0o757), "the cached folder {kernels} is writable by others (mode "
     "drwxr-xrwx), who could change the code tyrefit runs: run chmod go-w {kernels}, or point TYREFIT_CACHE at a "
     "folder of yours"),
])
def test_a_library_others_can_write_is_refused(monkeypatch, tmp_path, what, change, message):
    lib = _sq_library(monkeypatch, tmp_path)
    change(lib)
    with pytest.raises(OutputError) as err:
        codegen.cached_library("sq", _writer([]), codegen.find_compiler(), ["-O0", "-fPIC", "-shared"], what="sq")
    assert str(err.value) == f"TYREFIT_CACHE={tmp_path}: " * (what == "folder") + (
        "the kernel cache: " if what == "library" else "") + message.format(lib=lib, kernels=lib.parent)


def test_a_sticky_shared_cache_root_is_accepted(monkeypatch, tmp_path):
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared").chmod(0o1777)
    assert _sq_library(monkeypatch, tmp_path / "shared").is_file()


@pytest.mark.skipif(getattr(os, "geteuid", lambda: -1)() != 0,
                    reason="giving a file to another user needs root")
def test_a_library_of_another_user_is_refused(monkeypatch, tmp_path):
    lib = _sq_library(monkeypatch, tmp_path)
    os.chown(lib, 65534, -1)
    with pytest.raises(OutputError) as err:
        codegen.cached_library("sq", _writer([]), codegen.find_compiler(), ["-O0", "-fPIC", "-shared"], what="sq")
    assert str(err.value) == (f"the kernel cache: the cached library {lib} belongs to user 65534, not to you "
                              f"({os.getuid()}); tyrefit runs the code of cached libraries, so it uses only your "
                              "own: delete it")


def test_a_linked_library_is_refused_and_a_linked_cache_folder_is_checked_through(monkeypatch, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real, target_is_directory=True)
    lib = _sq_library(monkeypatch, tmp_path / "link")  # the cache root is a link to a private folder: accepted
    moved = lib.with_name("moved.so")
    lib.rename(moved)
    lib.symlink_to(moved)
    with pytest.raises(OutputError) as err:
        codegen.cached_library("sq", _writer([]), codegen.find_compiler(), ["-O0", "-fPIC", "-shared"], what="sq")
    assert str(err.value) == (f"the kernel cache: the cached library {lib} is a symbolic link; tyrefit runs the "
                              "code of cached libraries and loads only the files it compiled: delete the link")
