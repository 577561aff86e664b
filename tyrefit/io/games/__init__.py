"""Games: one :class:`Game` registration per game, made by the game's own module in this package.

A game is what ``tyrefit import KIND``, ``tyrefit record KIND`` and the loader (so ``tyrefit
inspect`` and ``tyrefit fit``) know of it: its name, its readers, how a capture is made and, for
a game that streams UDP, the capture format ``record`` writes and the port it listens on.  A game
module ends with::

    register_game(Game("toy", "a toy logger's dump", readers=(Reader("toy-log", ...),),
                       made_by="export one from the toy logger's menu"))

The games are found by importing every module of this package (:func:`discover`, through
:mod:`pkgutil`), so adding a game is adding one module here; nothing else names it.  The
modules that are no game (:mod:`.common`, :mod:`.capture`, :mod:`.f1_capture`) register nothing;
they stay light, since the CLI imports every module here to list the games in its help.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

from ..readers import Reader, register, unregister
from .capture import CaptureFormat


@dataclass(frozen=True)
class Game:
    """One game: what ``import``, ``record`` and the loader know of it."""

    name: str                    #: the KIND of ``tyrefit import`` / ``tyrefit record``, e.g. "f1"
    summary: str                 #: what its captures are, for ``tyrefit import --help``
    readers: tuple[Reader, ...]  #: the readers of its captures, asked in this order by ``import``
    made_by: str                 #: how a capture is made, said when a file is not one
    capture: CaptureFormat | None = None  #: what ``tyrefit record`` writes (None: the game streams no UDP)
    port: int | None = None      #: the UDP port the game sends to by default (for ``record``)
    record_summary: str = ""     #: what ``record`` listens to, for ``tyrefit record --help``

    def __post_init__(self) -> None:
        if not self.readers or not all(isinstance(r, Reader) for r in self.readers):
            raise TypeError(f"game {self.name!r}: readers must be a non-empty tuple of Reader")
        if (self.capture is None) != (self.port is None):
            raise TypeError(f"game {self.name!r}: a game that records needs both a capture format and a port")


_GAMES: dict[str, Game] = {}


def register_game(game: Game) -> Game:
    """Add a game (or replace the one of the same name) and register its readers with the loader."""
    if not isinstance(game, Game):
        raise TypeError(f"register_game() takes a Game, got {type(game).__name__}")
    old = _GAMES.pop(game.name, None)
    for reader in old.readers if old else ():
        unregister(reader.name)
    for reader in game.readers:
        register(reader)
    _GAMES[game.name] = game
    return game


def unregister_game(name: str) -> Game | None:
    """Remove a game and its readers; returns it (None if no game had that name)."""
    game = _GAMES.pop(name, None)
    for reader in game.readers if game else ():
        unregister(reader.name)
    return game


def discover() -> None:
    """Import every module of this package, so that each game module registers its game.

    Cheap after the first call (the modules are imported once); a module added to the package's
    path later is found on the next call.
    """
    for info in pkgutil.iter_modules(__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")


def games() -> list[Game]:
    """Every registered game, by name."""
    discover()
    return [_GAMES[name] for name in sorted(_GAMES)]


def recording_games() -> list[Game]:
    """The games ``tyrefit record`` can capture (those that stream UDP)."""
    return [g for g in games() if g.capture is not None]


def game(name: str) -> Game | None:
    """The game called ``name`` (None if there is none)."""
    discover()
    return _GAMES.get(name)


__all__ = ["Game", "register_game", "unregister_game", "discover", "games", "recording_games", "game"]
