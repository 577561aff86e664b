"""Bad-input cases: code from data files, bounded YAML, the discovery folder, trusted caches. Loaded by make_bad_inputs.py."""

from __future__ import annotations


def cases(corpus) -> list:
    """(Case, setup) pairs; corpus is make_bad_inputs (corpus.Case, corpus._text, ...)."""
    return []
