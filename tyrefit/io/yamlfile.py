"""Reading small YAML data files (parameter files, car descriptions) safely.

``yaml.safe_load`` only: no tag constructs an object or runs code.  The file is checked before it is
read (missing, a folder, a pipe or device, oversized), and a file that is not UTF-8 or not YAML is
refused with an error of the caller's type that names the file.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from ..exceptions import ParamsFileError, TyrefitError

__all__ = ["MAX_FILE_BYTES", "read_yaml_file", "parse_yaml_text", "check_schema", "short"]

#: the largest YAML data file read (parameter file, car description) [bytes]; real ones are a few kB
MAX_FILE_BYTES = 16 * 1024 * 1024


def read_yaml_file(path: str | os.PathLike, what: str, error: type[TyrefitError] = ParamsFileError) -> Any:
    """Parse a small YAML data file safely (no tags run code): ``error`` for a missing, special,
    oversized, non-UTF-8 or malformed file."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise error(f"{what} {str(p)!r} not found") from None
    except OSError as exc:
        raise error(f"{what} {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} {str(p)!r} is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} {str(p)!r} is not a regular file (a pipe or a device); give a file")
    if st.st_size > MAX_FILE_BYTES:
        raise error(f"{what} {str(p)!r} is {st.st_size / 2**20:.0f} MiB; files of more than "
                    f"{MAX_FILE_BYTES // 2**20} MiB are refused")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise error(f"{what} {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a text (UTF-8) file: undecodable byte at offset {exc.start}; "
                    f"give the YAML {what} written by tyrefit") from None
    return parse_yaml_text(text, str(p), error)


def parse_yaml_text(text: str, where: str, error: type[TyrefitError] = ParamsFileError) -> Any:
    """Parse YAML text safely (no tags run code): ``error`` naming ``where`` when it is not YAML."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{where}: not valid YAML ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise error(f"{where}: the YAML is nested too deeply") from None


def short(value: Any) -> str:
    """``repr(value)``, cut to 40 characters (for error messages about a file's content)."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_schema(data: dict, where: str, name: str, version: int, what: str,
                 error: type[TyrefitError] = ParamsFileError) -> None:
    """``error`` unless ``data["schema"]`` is ``{name: name, version: version}``."""
    schema = data.get("schema")
    if not isinstance(schema, dict) or schema.get("name") != name:
        raise error(f"{where}: schema: not a tyrefit {what}; the file must start with "
                    f"`schema: {{name: {name}, version: {version}}}`")
    if schema.get("version") != version:
        raise error(f"{where}: schema.version: {short(schema.get('version'))} is not supported "
                    f"(this tyrefit reads version {version})")
