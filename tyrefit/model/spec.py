"""The ``model`` block of a parameter file: a model described, and the model rebuilt from it.

:func:`thermal_model_from_spec` is the one place a ``model`` block becomes a
:class:`~tyrefit.model.ThermalModel`; :func:`model_spec` writes the block.  A user term
(Python code) is imported only when trusted, from the parameter file's folder, and only if
its file still has the recorded sha256.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..exceptions import ModelError, ParamsFileError, UntrustedCodeError
from ..io.yamlfile import short
from . import effects as _effects
from .model import MODEL_NAME, MODEL_VERSION, BuiltModel, ThermalModel
from .options import LEGACY_OPTIONS, ModelOptions
from .terms import BASELINE_TERM_NAMES, baseline_terms


def model_spec(model: ThermalModel | BuiltModel, *, base: str | os.PathLike | None = None) -> dict:
    """The ``model`` block: name, version, terms, and the extra effects with their options.

    A user term is recorded by its file (relative to ``base``, the parameter file's folder,
    when it lies below it), the class name and the file's sha256.
    """
    m = model.model if isinstance(model, BuiltModel) else model
    extras = []
    for t in [t for t in m.terms if t.name not in BASELINE_TERM_NAMES] + m.sensors:
        entry: dict[str, Any] = {"name": t.name}
        if t.config():
            entry["config"] = dict(t.config())
        src = getattr(t, "source", None)
        if src:
            file = Path(getattr(t, "source_file", src.rpartition(":")[0]))
            attr = src.rpartition(":")[2]
            rel = file
            if base is not None:
                try:
                    rel = Path(os.path.relpath(file.resolve(), Path(base).resolve()))
                except ValueError:  # another drive (Windows)
                    rel = file.resolve()
            entry["source"] = f"{rel.as_posix()}:{attr}"
            entry["sha256"] = getattr(t, "source_sha256", None) or _effects.file_sha256(file)
        extras.append(entry)
    spec: dict[str, Any] = {"name": MODEL_NAME, "version": MODEL_VERSION, "terms": [t.name for t in m.terms],
                            "sensors": [s.name for s in m.sensors], "effects": extras}
    options = m.options.non_default()
    if options:
        spec["options"] = options
    return spec


def user_terms(block: dict) -> list[dict]:
    """The entries of ``model.effects`` that name Python code (``source: file.py:Name``)."""
    effects = block.get("effects") or []
    return [e for e in effects if isinstance(e, dict) and e.get("source")]


def thermal_model_from_spec(block: dict, *, where: str = "model", base: str | os.PathLike | None = None,
                            trust_terms: bool = False) -> ThermalModel:
    """Rebuild the model a ``model`` block describes.

    A user term runs code, so it is imported only with ``trust_terms``; its file is then
    taken relative to ``base`` (the parameter file's folder), never the current folder,
    and must match the recorded sha256.
    """
    terms = block.get("terms")
    if not isinstance(terms, list) or not terms or not all(isinstance(t, str) for t in terms):
        raise ParamsFileError(f"{where}: model.terms must be a non-empty list of term names")
    sensors = block.get("sensors") or []
    if not isinstance(sensors, list) or not all(isinstance(t, str) for t in sensors):
        raise ParamsFileError(f"{where}: model.sensors must be a list of sensor names")
    effects = block.get("effects") or []
    if not isinstance(effects, list):
        raise ParamsFileError(f"{where}: model.effects must be a list of {{name: ..., config: ...}} entries")
    extras = {e["name"]: e for e in effects if isinstance(e, dict) and "name" in e}
    code = user_terms(block)
    if code and not trust_terms:
        e = code[0]
        sha = e.get("sha256")
        raise UntrustedCodeError(
            f"{where}: model term {e.get('name')!r} is Python code in {e['source']} "
            f"(sha256 {str(sha)[:16] + '…' if sha else 'not recorded'}); loading it runs that code. "
            "If you trust the file, add --trust-terms (API: tyrefit.params.load(path, trust_terms=True))")
    base_terms = {t.name: t for t in baseline_terms()}
    model_terms = []
    for name in terms:
        if name in base_terms:
            model_terms.append(base_terms[name])
            continue
        model_terms.append(_make_effect(name, extras.get(name, {}), where, base))
    sensor_objs = [_make_effect(name, extras.get(name, {}), where, base) for name in sensors]
    options = model_options_from_spec(block, where=where)
    try:
        model = ThermalModel(model_terms, options=options)
        return model.add(*sensor_objs) if sensor_objs else model
    except ModelError as exc:
        raise ParamsFileError(f"{where}: {exc}") from None


def model_options_from_spec(block: dict, *, where: str = "model") -> ModelOptions:
    """The model options a ``model`` block records, on top of those of its ``model.version``.

    A version-1 block (written before options existed) starts from
    :data:`~tyrefit.model.options.LEGACY_OPTIONS`; the current version from the paper's defaults.
    """
    version = block.get("version", MODEL_VERSION)
    version = str(version) if isinstance(version, (str, int)) and not isinstance(version, bool) else None
    if version != MODEL_VERSION and version not in LEGACY_OPTIONS:
        known = ", ".join(sorted({*LEGACY_OPTIONS, MODEL_VERSION}))
        raise ParamsFileError(f"{where}: model.version {short(block.get('version'))} is not supported "
                              f"(this tyrefit reads {known})")
    given = block.get("options") or {}
    if not isinstance(given, dict):
        raise ParamsFileError(f"{where}: model.options must be a mapping NAME: VALUE, got {short(given)}")
    try:
        return ModelOptions({**LEGACY_OPTIONS.get(version, {}), **{str(k): v for k, v in given.items()}})
    except ModelError as exc:
        raise ParamsFileError(f"{where}: model.options: {exc}") from None


def _make_effect(name: str, entry: dict, where: str, base: str | os.PathLike | None):
    try:
        if entry.get("source"):
            sha = entry.get("sha256")
            if not isinstance(sha, str) or len(sha) != 64:
                raise UntrustedCodeError(f"{where}: model term {name!r} ({entry['source']}) has no sha256 of its "
                                         "file, so tyrefit cannot tell that the code is the one that was fitted; "
                                         "refit to record it")
            return _effects.resolve(str(entry["source"]), base=base, sha256=sha)
        config = entry.get("config") or {}
        if not isinstance(config, dict):
            raise ParamsFileError(f"{where}: model.effects {name!r}: config must be a mapping")
        return _effects.get(name, **config)
    except (ModelError, TypeError) as exc:
        raise ParamsFileError(f"{where}: model term {name!r} cannot be rebuilt: {exc}") from None
