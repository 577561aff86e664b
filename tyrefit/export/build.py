"""What the compiled exports share: the C compiler, the FMI headers, running the compiler, packing an FMU."""

from __future__ import annotations

import platform
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .. import codegen
from ..exceptions import ExportError
from ..extras import require
from ..outputs import atomic_open

__all__ = ["compile_shared", "compiler", "fmi_headers", "library_suffix", "pack", "platform_folder",
           "units_element"]

#: what to install when there is no C compiler, by platform
_INSTALL = {"linux": "gcc (e.g. apt install gcc, dnf install gcc)", "darwin": "the Xcode command line tools "
            "(xcode-select --install)", "win32": "a C compiler (MinGW-w64 gcc or clang) on PATH"}


def compiler(what: str) -> str:
    """The system C compiler, or :class:`ExportError` naming what to install."""
    cc = codegen.find_compiler()
    if cc is None:
        need = _INSTALL.get(sys.platform, _INSTALL["linux"])
        raise ExportError(f"{what} needs a C compiler and none was found (cc, gcc or clang on PATH, or $CC); "
                          f"install {need}. --c and --casadi need no compiler")
    return cc


def fmi_headers() -> Path:
    """The folder of the FMI 2 and FMI 3 headers that FMPy ships."""
    fmpy = require("export", "fmpy", what="building an FMU (the FMI headers come with FMPy)")
    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi3Functions.h").is_file() or not (folder / "fmi2Functions.h").is_file():
        raise ExportError(f"the FMI headers are missing from FMPy's {folder}; reinstall it: "
                          "pip install --force-reinstall 'tyrefit[export]'")
    return folder


def compile_shared(cc: str, sources: list[Path], output: Path, includes: list[Path], what: str) -> None:
    """Compile C ``sources`` into the shared library ``output``; :class:`ExportError` with the compiler's
    first lines if it fails."""
    flags = ["-O2", "-shared", "-fPIC"] + [f"-I{i}" for i in includes]
    proc = subprocess.run([cc, *flags, "-o", str(output), *map(str, sources), "-lm"], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        first = " ".join(proc.stderr.strip().splitlines()[:3])[:400]
        raise ExportError(f"compiling {what} with {cc} failed: {first or f'exit status {proc.returncode}'}")


def platform_folder(fmi: int) -> str:
    """The folder under ``binaries/`` of this platform, in FMI 2 or FMI 3 naming."""
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    system = {"linux": "linux", "darwin": "darwin", "win32": "windows"}.get(sys.platform, sys.platform)
    if fmi == 3:
        return f"{arch}-{system}"
    bits = "64" if sys.maxsize > 2**32 else "32"
    return {"linux": "linux", "darwin": "darwin", "windows": "win"}[system] + bits


def library_suffix() -> str:
    """The file suffix of a shared library on this platform."""
    return {"darwin": ".dylib", "win32": ".dll"}.get(sys.platform, ".so")


def pack(files: dict[Path, str], target: str | Path) -> Path:
    """Zip ``{local file: path in the archive}`` into the FMU ``target``, atomically."""
    with atomic_open(target, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as z:
        for local, arcname in sorted(files.items(), key=lambda kv: kv[1]):
            z.write(local, arcname)
    return Path(target)


def units_element(definitions: list[tuple[str, dict[str, int], float, float]]) -> ET.Element:
    """The ``UnitDefinitions`` element (FMI 2 and 3 alike) of ``(name, base exponents, factor, offset)``."""
    units = ET.Element("UnitDefinitions")
    for name, base, factor, offset in definitions:
        unit = ET.SubElement(units, "Unit", {"name": name})
        if base:
            attrs = {k: str(e) for k, e in base.items()}
            if factor != 1.0:
                attrs["factor"] = repr(factor)
            if offset:
                attrs["offset"] = repr(offset)
            ET.SubElement(unit, "BaseUnit", attrs)
    return units
