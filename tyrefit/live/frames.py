"""What a live source hands the estimator: one :class:`Frame` per sample, and the counted stream warnings.

A frame holds the canonical channels of one sample (``fx_FL``, ``speed``, ...), the tread readings
that came with it, the lap and lap distance.  :class:`StreamLog` counts what a source drops or
handles (malformed packets, another car, a restart): each kind is said once, with its count kept,
so a bad packet never stops the stream and never passes in silence.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

__all__ = ["Frame", "StreamLog"]


@dataclass(frozen=True)
class Frame:
    """One sample of a stream."""

    t: float                                                 #: the stream's own clock [s]
    channels: dict[str, float]                               #: canonical channel -> value (SI, degC)
    readings: dict[str, float] = field(default_factory=dict)  #: corner -> tread reading [degC]
    lap: int | None = None
    distance: float | None = None                            #: lap distance [m]
    #: the stream restarted before this frame (a new session): the filters start again
    restart: bool = False


class StreamLog:
    """Counted warnings of a stream: :meth:`warn` says a kind once (through ``on_new``) and counts every one."""

    def __init__(self, on_new: Callable[[str], None] | None = None) -> None:
        self.counts: Counter = Counter()
        self.first: dict[str, str] = {}
        self.on_new = on_new

    def warn(self, kind: str, message: str, n: int = 1) -> None:
        if kind not in self.first:
            self.first[kind] = message
            if self.on_new is not None:
                self.on_new(message)
        self.counts[kind] += n

    def summary(self) -> list[str]:
        """One line per kind: its count and the first message."""
        return [f"{self.counts[k]} x {k}: {self.first[k]}" for k in self.first]
