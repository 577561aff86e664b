"""Reading small YAML data files (parameter files, car descriptions, compounds, channel maps) safely.

Every YAML file tyrefit reads goes through :func:`parse_yaml`.  It uses the safe loader only (no tag
constructs an object or runs code) and is bounded: before anything is built, one pass over the
parser's events refuses a document of more than :data:`MAX_YAML_BYTES`, nested deeper than
:data:`MAX_DEPTH`, of more than :data:`MAX_NODES` values once its aliases are expanded, or whose
aliases alone expand to more than :data:`MAX_ALIAS_NODES` values (a "billion laughs" file of a few
hundred bytes that would expand to 10^9 values is refused after reading about
:data:`MAX_ALIAS_NODES` events, in milliseconds).  Real files are far inside these limits: a
parameter file is a few kB, a few thousand values, nested six deep, with no aliases.

:func:`read_yaml_file` also checks the file before it is read (missing, a folder, a pipe or device,
oversized), and a file that is not UTF-8 or not YAML is refused with an error of the caller's type
that names the file.  No message reprs an unbounded value (:func:`short` cuts at 40 characters).
"""

from __future__ import annotations

import os
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml

from .exceptions import ParamsFileError, TyrefitError

__all__ = ["MAX_ALIAS_NODES", "MAX_DEPTH", "MAX_NODES", "MAX_YAML_BYTES", "check_schema",
           "parse_yaml", "read_small_file", "read_yaml_file", "short"]

#: the largest YAML data file read (parameter file, car, compound, channel map) [bytes]; real ones are a few kB
MAX_YAML_BYTES = 1024 * 1024
#: the deepest nesting of mappings and sequences (a parameter file nests six deep)
MAX_DEPTH = 32
#: the most values (scalars, mappings, sequences) a document may hold, its aliases expanded
MAX_NODES = 200_000
#: the most values a document's aliases may stand for, all uses together
MAX_ALIAS_NODES = 10_000

#: the C parser when PyYAML has it (about 25 times faster), else the pure-Python one; both safe
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _check_bounds(text: str, where: str, error: type[TyrefitError]) -> None:
    """``error`` when the document is deeper, larger or expands (through aliases) further than the limits.

    One pass over the parser's events: the size of each anchored value is known when it ends, and
    each alias adds that size, so the expansion is counted without building anything."""
    sizes: dict[str, int] = {}
    stack: list[list] = []  # [values so far, anchor] of each open mapping or sequence
    total = aliased = 0
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            stack.append([1, event.anchor])
            if len(stack) > MAX_DEPTH:
                raise error(f"{where}: the YAML nests mappings and lists more than {MAX_DEPTH} deep; "
                            "tyrefit's data files nest a few levels deep; is it the right file?")
            continue
        if isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            size, anchor = stack.pop()
        elif isinstance(event, yaml.ScalarEvent):
            size, anchor = 1, event.anchor
        elif isinstance(event, yaml.AliasEvent):
            if any(a == event.anchor for _, a in stack):
                raise error(f"{where}: the YAML's alias *{str(event.anchor)[:40]} is inside the value it names "
                            "(a loop); tyrefit's data files need no aliases: write the values out")
            size, anchor = sizes.get(event.anchor, 1), None
            aliased += size
            if aliased > MAX_ALIAS_NODES:
                raise error(f"{where}: the YAML's aliases (*name) stand for more than {MAX_ALIAS_NODES} values "
                            "(an alias bomb?); tyrefit's data files need no aliases: write the values out")
        else:
            continue
        if anchor is not None:
            sizes[anchor] = size
        if stack:
            stack[-1][0] += size
        else:
            total += size
        if total + sum(s for s, _ in stack) > MAX_NODES:
            raise error(f"{where}: the YAML holds more than {MAX_NODES} values (aliases expanded); "
                        "tyrefit's data files hold a few thousand; is it the right file?")


def parse_yaml(text: str, where: str, error: type[TyrefitError] = ParamsFileError) -> Any:
    """The document of ``text`` (safe loader), refused with ``error`` (naming ``where``) when it is not
    YAML or is larger, deeper or expands further than :data:`MAX_YAML_BYTES`, :data:`MAX_DEPTH`,
    :data:`MAX_NODES` and :data:`MAX_ALIAS_NODES` allow. ``yaml.YAMLError`` of a malformed document
    is re-raised for the caller to word."""
    if len(text) > MAX_YAML_BYTES:
        raise error(f"{where}: {len(text) / 2**20:.1f} MiB of YAML; files of more than "
                    f"{MAX_YAML_BYTES // 2**20} MiB are refused (tyrefit's data files are a few kB)")
    try:
        _check_bounds(text, where, error)
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader
    except RecursionError:
        raise error(f"{where}: the YAML is nested too deeply") from None


def read_small_file(path: str | os.PathLike, what: str, error: type[TyrefitError], max_bytes: int) -> bytes:
    """The bytes of a small data file, read once: ``error`` (naming ``what``) for a missing file, a folder,
    a pipe or device, or one of more than ``max_bytes``."""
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
    if st.st_size > max_bytes:
        raise error(f"{what} {str(p)!r} is {st.st_size / 2**20:.1f} MiB; files of more than "
                    f"{max_bytes // 2**20} MiB are refused (tyrefit's data files are a few kB)")
    try:
        with open(p, "rb") as fh:
            return fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{what} {str(p)!r} cannot be read: {exc.strerror or exc}") from None


def read_yaml_file(path: str | os.PathLike, what: str, error: type[TyrefitError] = ParamsFileError) -> Any:
    """Parse a small YAML data file safely (no tags run code): ``error`` for a missing, special,
    oversized, non-UTF-8, malformed or unbounded (:func:`parse_yaml`) file."""
    p = Path(path)
    raw = read_small_file(p, what, error, MAX_YAML_BYTES)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a text (UTF-8) file: undecodable byte at offset {exc.start}; "
                    f"give the YAML {what} written by tyrefit") from None
    try:
        return parse_yaml(text, str(p), error)
    except yaml.YAMLError as exc:
        raise error(f"{p}: not valid YAML ({str(exc).splitlines()[0]})") from None


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxother = 3, 60, 60
_SHORT.maxlist = _SHORT.maxtuple = _SHORT.maxdict = _SHORT.maxset = 6


def short(value: Any) -> str:
    """A repr of ``value`` cut to 40 characters (for error messages about a file's content); a large or
    deeply nested value is never repr-ed whole."""
    text = _SHORT.repr(value)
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
