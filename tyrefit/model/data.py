"""What an effect may learn from the data before it is built (:meth:`Term.configure`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..exceptions import ModelError

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry


class NotApplicable(ModelError):
    """The effect cannot be built on this data (it needs a channel the recording lacks)."""


@dataclass(frozen=True)
class DataContext:
    """The lap length and the channels a recording has: all an effect's ``configure`` sees."""

    #: lap length [m]; NaN when the recording has no distance channel
    lap_length: float = math.nan
    #: canonical base names of the channels present (and of constants standing in for them)
    channels: frozenset[str] = frozenset()

    @classmethod
    def of(cls, tel: "Telemetry") -> "DataContext":
        from ..io.schema import split_column

        names = {split_column(c)[0] for c in tel.data.columns} | {split_column(c)[0] for c in tel.meta.constants}
        return cls(tel.lap_length(), frozenset(names))

    def require(self, effect: str, channel: str, why: str) -> None:
        """NotApplicable unless the recording has ``channel``."""
        if channel not in self.channels:
            raise NotApplicable(f"{effect} needs a {channel!r} channel ({why}); this recording has none")


__all__ = ["DataContext", "NotApplicable"]
