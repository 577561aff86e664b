"""Units of discovered features: pint products and quotients in pint's short form."""

from __future__ import annotations

from functools import lru_cache

__all__ = ["unit_of"]


@lru_cache(maxsize=1)
def _registry():
    import pint

    return pint.UnitRegistry()


@lru_cache(maxsize=4096)
def unit_of(*units: str, divide: str | None = None) -> str:
    """The product of ``units`` (pint spellings, "1" dimensionless), over ``divide``, in pint's short form."""
    ureg = _registry()
    q = ureg.Quantity(1.0, "")
    for u in units:
        q = q * ureg.Quantity(1.0, u)
    if divide is not None:
        q = q / ureg.Quantity(1.0, divide)
    text = f"{q.units:~C}"
    return text or "1"
