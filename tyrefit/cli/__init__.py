"""Command-line interface: a thin layer over the tyrefit API.

Each command parses its options, calls the API and renders the result's
``to_dict()`` with :mod:`tyrefit.report.terminal`.  :func:`main` is the console
script; its exception policy is in :mod:`.app`.  The commands live in
:mod:`.data` (inspect, fit, simulate, synth), :mod:`.batch` (batch, trend), :mod:`.diagnosis` (diagnose,
compare, report), :mod:`.race` (race, strategy), :mod:`.export` (export) and :mod:`.live` (live).
"""

from __future__ import annotations

from . import batch, data, diagnosis, export, games, live, race  # noqa: F401  (registering the commands, in --help order)
from .app import app, main

__all__ = ["app", "main"]
