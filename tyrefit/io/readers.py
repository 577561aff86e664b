"""The telemetry readers: each says how it recognises its format and how it reads it, and registers.

:func:`tyrefit.io.load` asks the registered readers in turn, highest ``priority``
first, whether they recognise a file from its first 64 KiB; the first that does
reads it into a :class:`~tyrefit.io.raw.RawRecording`.  The built-in readers
(MCAP, MoTeC i2 CSV, canonical CSV) register here, and each game's readers
through its :class:`~tyrefit.io.games.Game` (:mod:`tyrefit.io.games`), all
through the same :func:`register` a user calls:

>>> from tyrefit.io.readers import Reader, register
>>> register(Reader("my-logger", "My logger's binary dump",
...                 recognise=lambda path, head: head.startswith(b"MYLOG"),
...                 read=my_read, priority=50))

``recognise`` may raise :class:`~tyrefit.exceptions.FileFormatError` for a file
that is clearly its format but broken (an MCAP cut inside its magic bytes).
``read(path, channel_map, diagnostics)`` returns the raw channels with their
own time stamps and declared units; the loader converts units and aligns.
A reader that reads without a channel map of the user's names its preset in
``default_map``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..exceptions import FileFormatError
from .channel_map import ChannelMap
from .csv.text import sniff_text
from .mcap.reader import MAGIC, read_mcap
from .raw import Diagnostics, RawRecording

Recognise = Callable[[Path, bytes], bool]
Read = Callable[[Path, ChannelMap, Diagnostics], RawRecording]


@dataclass(frozen=True)
class Reader:
    """One telemetry format: its name, how it is recognised, how it is read."""

    name: str              #: e.g. "mcap"; recorded as ``meta.format``'s family
    description: str       #: one line for ``tyrefit inspect`` and errors
    recognise: Recognise   #: (path, first bytes) -> True if this reader reads the file
    read: Read             #: (path, channel map, diagnostics) -> RawRecording
    priority: int = 0      #: readers are asked highest first; the plain-text CSV fallback is last
    default_map: str | None = None  #: preset used when the user gives no channel map


_READERS: dict[str, Reader] = {}


def register(reader: Reader) -> Reader:
    """Add a reader (or replace the one of the same name); returns it."""
    if not isinstance(reader, Reader):
        raise TypeError(f"register() takes a Reader, got {type(reader).__name__}")
    _READERS[reader.name] = reader
    return reader


def unregister(name: str) -> Reader | None:
    """Remove a reader by name; returns it (None if none had that name)."""
    return _READERS.pop(name, None)


def readers() -> list[Reader]:
    """The registered readers in the order they are asked."""
    return sorted(_READERS.values(), key=lambda r: -r.priority)


def reader_for(path: Path, head: bytes) -> Reader:
    """The first reader that recognises the file (FileFormatError if none does)."""
    for reader in readers():
        if reader.recognise(path, head):
            return reader
    names = ", ".join(r.name for r in readers())
    raise FileFormatError(f"{path}: no reader recognises this file (known formats: {names})")


# ------------------------------------------------------------------ built-in readers
def _is_mcap(path: Path, head: bytes) -> bool:
    if head.startswith(MAGIC):
        return True
    if MAGIC.startswith(head):
        raise FileFormatError(f"{path}: MCAP file cut off inside its magic bytes")
    return False


def _is_motec(path: Path, head: bytes) -> bool:
    from .csv.reader import first_text_line, is_motec  # pandas, loaded when a file is read

    try:
        sniff_text(path, head)
    except FileFormatError:
        return False  # not text: the CSV fallback says what it looks like
    return is_motec(first_text_line(head))


def _is_text(path: Path, head: bytes) -> bool:
    sniff_text(path, head)
    return True


def _read_csv(path: Path, cmap: ChannelMap, diag: Diagnostics) -> RawRecording:
    from .csv.reader import read_csv

    return read_csv(path, cmap)


register(Reader("mcap", "MCAP (JSON, ROS 2 or protobuf messages)", _is_mcap, read_mcap, priority=100))
register(Reader("motec-csv", "MoTeC i2 CSV export", _is_motec, _read_csv, priority=10,
                default_map="motec_example"))
register(Reader("csv", "CSV text with canonical (or mapped) column names", _is_text, _read_csv,
                priority=-1000))

__all__ = ["Reader", "register", "unregister", "readers", "reader_for"]
