"""Shared fixtures: synthetic stints are generated once per test session."""

from __future__ import annotations

import os

import matplotlib
import pytest

matplotlib.use("Agg")


@pytest.fixture(scope="session")
def synth_cache(tmp_path_factory):
    """Generate (once) and write synthetic stints; returns a function key -> (path, truth)."""
    from tyrefit.synth.generator import generate

    root = tmp_path_factory.mktemp("synth")
    cache: dict = {}

    def get(n_laps=3, seed=1, effects=None, params=None, suffix=".mcap", **kw):
        key = (n_laps, seed, tuple(sorted((effects or {}).items())), repr(kw.get("extra_terms")),
               tuple(sorted((c, tuple(sorted(v.items()))) for c, v in (params or {}).items())),
               suffix, tuple(sorted((k, repr(v)) for k, v in kw.items())))
        if key not in cache:
            if "extra_terms" in kw:
                kw = dict(kw, extra_terms=[(t, dict(v)) for t, v in kw["extra_terms"]])
            syn = generate(n_laps, seed=seed, effects=effects, params=params, **kw)
            path = root / f"stint_{len(cache)}{suffix}"
            syn.write(path)
            cache[key] = (path, syn)
        return cache[key]

    return get
