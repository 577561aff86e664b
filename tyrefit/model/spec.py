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

from ..exceptions import ModelError, OutputError, ParamsFileError, UntrustedCodeError
from ..yamlfile import short
from . import effects as _effects
from .model import MODEL_NAME, MODEL_VERSION, BuiltModel, ThermalModel
from .options import LEGACY_OPTIONS, ModelOptions
from .terms import BASELINE_TERM_NAMES, baseline_terms
from .userterms import contained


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
                check_term_file(file, Path(base))
                rel = Path(os.path.relpath(file.resolve(), Path(base).resolve()))
            entry["source"] = f"{rel.as_posix()}:{attr}"
            entry["sha256"] = getattr(t, "source_sha256", None) or _effects.file_sha256(file)
        extras.append(entry)
    spec: dict[str, Any] = {"name": MODEL_NAME, "version": MODEL_VERSION, "terms": [t.name for t in m.terms],
                            "sensors": [s.name for s in m.sensors], "effects": extras}
    options = m.options.non_default()
    if options:
        spec["options"] = options
    return spec


def check_term_file(file: str | os.PathLike, folder: str | os.PathLike, option: str = "a user term") -> None:
    """:class:`OutputError` unless the term file ``file`` lies in ``folder`` (the parameter file's) or below:
    a parameter file loads terms only from there (:func:`tyrefit.model.userterms.contained`)."""
    f, root = Path(file).resolve(), Path(folder).resolve()
    if not f.is_relative_to(root):
        raise OutputError(f"the term file {file} of {option} is outside {root}, the folder of the parameter "
                          "file, which loads terms only from its own folder or below: write the parameter file "
                          f"into {f.parent} (or a folder above it), or copy the term file beside it")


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
    for name in [*terms, *sensors]:
        if ":" in name and not (extras.get(name) or {}).get("source"):
            raise UntrustedCodeError(
                f"{where}: model term {short(name)} names Python code with no recorded sha256; a parameter file "
                "loads code only from a model.effects entry with its source and sha256, as tyrefit fit writes it, "
                "and only with --trust-terms; refit with --add FILE.py:NAME to record it")
    code = user_terms(block)
    if code and not trust_terms:
        e = code[0]
        sha = e.get("sha256")
        raise UntrustedCodeError(
            f"{where}: model term {short(e.get('name'))} is Python code in {str(e['source'])[:80]} "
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
            return _user_term(name, entry, where, base)
        config = entry.get("config") or {}
        if not isinstance(config, dict):
            raise ParamsFileError(f"{where}: model.effects {short(name)}: config must be a mapping")
        return _effects.library(name, **config)
    except (ModelError, TypeError) as exc:
        raise ParamsFileError(f"{where}: model term {name!r} cannot be rebuilt: {exc}") from None


def _user_term(name: str, entry: dict, where: str, base: str | os.PathLike | None):
    """A trusted user term: its file inside the parameter file's folder, its bytes matching the recorded hash."""
    source, sha = entry["source"], entry.get("sha256")
    if not isinstance(source, str) or ":" not in source:
        raise ParamsFileError(f"{where}: model.effects {short(name)}: source must be FILE.py:NAME, "
                              f"got {short(source)}")
    if not isinstance(sha, str) or len(sha) != 64:
        raise UntrustedCodeError(f"{where}: model term {short(name)} ({str(source)[:80]}) has no sha256 of its "
                                 "file, so tyrefit cannot tell that the code is the one that was fitted; "
                                 "refit to record it")
    path, _, attr = source.rpartition(":")
    file = contained(path, base if base is not None else ".", where)
    return _effects.resolve(f"{file}:{attr}", sha256=sha)
