"""Named model options: every place where tyrefit may depart from the printed equations.

The default of every option is the reference paper as printed (West & Limebeer
2020, eqs. 1-14).  An option changes one expression of the model; it is part of
the model's identity (:meth:`~tyrefit.model.ThermalModel.signature`), recorded
in the parameter file (``model.options``, non-default values only) and rebuilt
when the file is loaded.  ``docs/model.md`` lists every departure, these options
and the guards that are always on.

>>> ThermalModel(options={"c_s_beyond_alpha_c": "saturate"})   # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator, Mapping

from ..exceptions import ModelError

#: eq. 10 beyond the reference slip angle: the option's name and its values
C_S_BEYOND_ALPHA_C = "c_s_beyond_alpha_c"
CS_LINE = "line"
CS_SATURATE = "saturate"


@dataclass(frozen=True)
class ModelOption:
    """One named option: its values (the first is the paper as printed) and what it changes."""

    name: str
    choices: tuple[str, ...]
    equation: str
    doc: str

    @property
    def default(self) -> str:
        return self.choices[0]


#: every model option, by name; the first choice of each is the default (the paper as printed)
OPTIONS: dict[str, ModelOption] = {
    C_S_BEYOND_ALPHA_C: ModelOption(
        C_S_BEYOND_ALPHA_C, (CS_LINE, CS_SATURATE), "10",
        "c_s(alpha) for |alpha| > alpha_c.  'line': eq. 10's straight line "
        "c_s1 + (c_s2 - c_s1) |alpha| / alpha_c, capped smoothly at 1 (a share of the contact "
        "patch cannot exceed 1; the cap is reached at |alpha| = 1.4 alpha_c).  'saturate': "
        "held smoothly at c_s2 beyond alpha_c (tyrefit before model version 2)."),
}

#: options a parameter file of an older ``model.version`` was fitted with (when it records none)
LEGACY_OPTIONS: dict[str, dict[str, str]] = {
    "1": {C_S_BEYOND_ALPHA_C: CS_SATURATE},
}


class ModelOptions(Mapping[str, str]):
    """A validated, immutable set of model options; options not given take their default.

    ``ModelOptions({"c_s_beyond_alpha_c": "saturate"})``; an unknown name or value
    raises :class:`~tyrefit.exceptions.ModelError` naming the known ones.
    """

    def __init__(self, values: Mapping[str, str] | None = None) -> None:
        given = dict(values or {})
        unknown = sorted(set(given) - set(OPTIONS))
        if unknown:
            raise ModelError(f"unknown model option(s) {', '.join(map(repr, unknown))}; known: "
                             + "; ".join(f"{o.name} ({'|'.join(o.choices)})" for o in OPTIONS.values()))
        resolved: dict[str, str] = {}
        for name, opt in OPTIONS.items():
            value = given.get(name, opt.default)
            if not isinstance(value, str) or value not in opt.choices:
                raise ModelError(f"model option {name}={value!r} is not allowed; "
                                 f"choose one of {', '.join(opt.choices)} (default {opt.default})")
            resolved[name] = value
        self._values = resolved

    @classmethod
    def coerce(cls, options: "ModelOptions | Mapping[str, str] | None") -> "ModelOptions":
        """``options`` itself when it is already validated, else the validated options it names."""
        return options if isinstance(options, ModelOptions) else cls(options)

    @classmethod
    def parse(cls, specs: Iterable[str]) -> "ModelOptions":
        """Options from ``NAME=VALUE`` strings (the CLI's ``--model-option``)."""
        values: dict[str, str] = {}
        for spec in specs:
            name, sep, value = str(spec).partition("=")
            if not sep or not name.strip() or not value.strip():
                raise ModelError(f"model option {spec!r}: expected NAME=VALUE, e.g. {C_S_BEYOND_ALPHA_C}={CS_SATURATE}")
            values[name.strip()] = value.strip()
        return cls(values)

    def non_default(self) -> dict[str, str]:
        """The options that depart from the paper as printed (what a parameter file records)."""
        return {n: v for n, v in self._values.items() if v != OPTIONS[n].default}

    def replace(self, **changes: str) -> "ModelOptions":
        return ModelOptions({**self._values, **changes})

    def __getitem__(self, name: str) -> str:
        try:
            return self._values[name]
        except KeyError:
            raise ModelError(f"unknown model option {name!r}; known: {', '.join(OPTIONS)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._values.items())))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return dict(self._values) == dict(other)
        return NotImplemented

    def __repr__(self) -> str:
        return f"ModelOptions({self.non_default()!r})"
