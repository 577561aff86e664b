"""Bad-input cases: batch, trend, games and recorders, car files, race and strategy arguments. Loaded by make_bad_inputs.py."""

from __future__ import annotations


def cases(corpus) -> list:
    """(Case, setup) pairs; corpus is make_bad_inputs (corpus.Case, corpus._text, ...)."""
    return []
