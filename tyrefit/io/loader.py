"""``tyrefit.io.load``: one entry point for every telemetry file.

The format is recognised from the content, not the file name, by the readers
registered in :mod:`tyrefit.io.readers` and by the games of
:mod:`tyrefit.io.games` (MCAP by its magic bytes, a MoTeC i2 export by its
``Format,MoTeC CSV File`` first line, anything else must be CSV text).  Only regular files are read: a folder, a named pipe, a device or a
socket is refused before it is opened, and so are broken symbolic links.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shlex
import stat
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..exceptions import FileFormatError
from .align import build_telemetry, convert_units
from .channel_map import ChannelMap, preset, resolve_channel_map
from .games import discover
from .raw import Diagnostics, RawRecording
from .readers import reader_for
from .schema import MODEL_INPUTS
from .telemetry import Telemetry, derived_from_provenance

ChannelMapSpec = ChannelMap | str | Path | Mapping[str, Any] | None
_SNIFF_BYTES = 64 * 1024


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


_SPECIAL_FILES = (
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _stat_error(path: Path, exc: OSError) -> FileFormatError:
    """The message for an ``os.stat`` failure: missing, dangling link, link loop, permission."""
    if exc.errno == errno.ELOOP:
        return FileFormatError(f"{path}: symbolic link loop (the link leads back to itself); fix the link or "
                               "pass the file it should point to")
    if exc.errno == errno.ENOENT:
        if os.path.islink(path):
            return FileFormatError(f"{path}: dangling symbolic link: it points to {os.readlink(path)!r}, which "
                                   "does not exist; fix the link or pass the file itself")
        return FileFormatError(f"{path}: no such file")
    if exc.errno == errno.ENOTDIR:
        return FileFormatError(f"{path}: no such file (a part of the path is a file, not a folder)")
    if exc.errno in (errno.EACCES, errno.EPERM):
        return FileFormatError(f"{path}: cannot be read (Permission denied on a folder of the path); "
                               "fix the folder's permissions")
    return FileFormatError(f"{path}: cannot be read ({exc.strerror or exc})")


def _nonblocking(name: str, flags: int) -> int:
    """``open`` opener that never waits: a FIFO swapped in after the check returns at once."""
    return os.open(name, flags | getattr(os, "O_NONBLOCK", 0))


def _not_regular(path: Path, mode: int) -> FileFormatError | None:
    if stat.S_ISDIR(mode):
        return FileFormatError(f"{path}: is a directory (a folder), not a telemetry file; pass one .mcap or "
                               ".csv file from it")
    if stat.S_ISREG(mode):
        return None
    kind = next((k for test, k in _SPECIAL_FILES if test(mode)), "a special file")
    return FileFormatError(f"{path}: is {kind}, not a regular file; tyrefit reads only regular files: save the "
                           "data to a file first")


def _open_check(path: Path) -> bytes:
    """The first bytes of ``path``; FileFormatError for a missing, unreadable, empty or non-regular file.

    The file is looked at with ``os.stat`` first, so a named pipe, a device
    or a socket is refused without being opened for reading.
    """
    try:
        st = os.stat(path)
    except OSError as exc:
        raise _stat_error(path, exc) from None
    refused = _not_regular(path, st.st_mode)
    if refused is not None:
        raise refused
    try:
        with open(path, "rb", opener=_nonblocking) as fh:
            refused = _not_regular(path, os.fstat(fh.fileno()).st_mode)
            if refused is not None:
                raise refused
            head = fh.read(_SNIFF_BYTES)
    except PermissionError as exc:
        raise FileFormatError(f"{path}: cannot be read ({exc.strerror or 'Permission denied'}); fix the file's "
                              f"permissions, e.g. `chmod u+r {shlex.quote(str(path))}`") from None
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not head:
        raise FileFormatError(f"{path}: the file is empty")
    return head


def detect_format(path: str | Path) -> str:
    """The name of the registered reader that reads the file (``"mcap"``, ``"motec-csv"``, ``"csv"``, ...)."""
    path = Path(path)
    discover()
    return reader_for(path, _open_check(path)).name


def read_raw(path: str | Path, channel_map: ChannelMapSpec = None,
             diag: Diagnostics | None = None) -> tuple[RawRecording, ChannelMap]:
    """Read a file into raw channels (own time stamps, declared units), with the resolved map.

    A file loaded without a channel map uses its reader's default preset, if any
    (``motec_example`` for a MoTeC CSV).
    """
    path = Path(path)
    diag = diag or Diagnostics()
    discover()
    reader = reader_for(path, _open_check(path))
    if reader.default_map is not None and channel_map is None:
        cmap = preset(reader.default_map).with_defaults()
    else:
        cmap = resolve_channel_map(channel_map)
    rec = reader.read(path, cmap, diag)
    rec.sha256 = sha256_of(path)
    return rec, cmap


def load(path: str | Path, channel_map: ChannelMapSpec = None, *, grid_rate: float | None = None,
         ambient_temp: float | None = None, track_temp: float | None = None,
         inputs: Sequence[str] = MODEL_INPUTS) -> Telemetry:
    """Load a telemetry file (MCAP or CSV) into a :class:`~tyrefit.io.telemetry.Telemetry`.

    Parameters
    ----------
    path
        MCAP (JSON, ROS 2 or protobuf messages; any chunk compression; indexed
        or not; truncated files are salvaged) or CSV (canonical or MoTeC i2).
    channel_map
        None (canonical names / default MCAP layout), a preset name
        (``"canonical"``, ``"motec_example"``), a YAML path, a dict or a
        :class:`~tyrefit.io.channel_map.ChannelMap`.
    grid_rate
        rate [Hz] of the uniform time grid; default: the rate of the fastest
        required input channel (the force rate).
    ambient_temp, track_temp
        constants [°C] used when the file has no such channel (defaults
        25 °C and 35 °C, recorded in ``meta.constants``).
    inputs
        base names of the model inputs, required per corner (default the wheel inputs,
        :data:`~tyrefit.io.schema.MODEL_INPUTS`).  ``DERIVE_INPUTS`` reads a file whose wheel
        inputs are to be estimated from the car's motion (:func:`tyrefit.vehicle.derive.derive_file`):
        only speed and the tread temperatures are then required.

    Channels the file's provenance marks as derived are listed in ``meta.derived``.

    Data-quality problems that were handled are issued as
    :class:`~tyrefit.exceptions.TelemetryWarning` and listed in
    ``meta.warnings``; problems the user must fix raise a
    :class:`~tyrefit.exceptions.TelemetryError` subclass.  See
    :mod:`tyrefit.io.align` for the alignment rules.
    """
    diag = Diagnostics()
    rec, cmap = read_raw(path, channel_map, diag)
    convert_units(rec, diag)
    tel = build_telemetry(rec, cmap, diag, grid_rate=grid_rate, ambient_temp=ambient_temp,
                          track_temp=track_temp, inputs=inputs)
    tel.meta.derived = {k: v for k, v in derived_from_provenance(tel.meta.provenance, tel.meta.source).items()
                        if k in tel.data.columns}
    return tel
