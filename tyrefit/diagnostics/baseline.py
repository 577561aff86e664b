"""The fitted model a diagnosis (or a discovery) starts from, one corner at a time."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

from ..fitting import FitResult
from ..model.model import ThermalModel
from ..model.parameters import Parameters
from ..model.simulator import GapPolicy

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry
    from ..params import ParamsFile


@dataclass
class Baseline:
    """The fitted model of one corner: the model, its fitted parameters, the gap policy and the fit's start."""

    model: ThermalModel
    params: Parameters
    source: str
    #: the gap policy the baseline was fitted with: the diagnosis replays it alike
    gaps: GapPolicy = field(default_factory=GapPolicy)
    #: the fitted initial state ({"tread_temp_C", "carcass_temp_C"}), the sha256 of the one recording
    #: and the laps it was fitted on: a diagnosis of that same recording and laps starts from it
    initial: dict[str, float] | None = None
    fitted_on: str = ""
    laps: tuple[int, ...] = ()

    @property
    def values(self) -> dict[str, float]:
        """Parameter name -> fitted value."""
        return self.params.valuesdict()

    @property
    def free(self) -> list[str]:
        """The parameters the fit varied."""
        return self.params.free

    def initial_for(self, tel: "Telemetry") -> dict[str, float] | None:
        """The fitted initial state if ``tel`` is the recording (and laps) the baseline was fitted on."""
        same = bool(self.fitted_on) and self.fitted_on == tel.meta.sha256 and tuple(tel.lap_numbers) == self.laps
        return dict(self.initial) if same and self.initial else None


def baselines(params: "ParamsFile | FitResult", corners: Sequence[str]) -> dict[str, Baseline]:
    """One Baseline per corner of a fit result or a parameter file."""
    out = {}
    if isinstance(params, FitResult):
        m = params.model.model
        one = params.sources[0]["sha256"] if len(params.sources) == 1 else ""
        for c in corners:
            if c in params.corners:
                f = params.corners[c]
                out[c] = Baseline(m, f.parameters(), "fit result", params.options.gaps, dict(f.initial_states[0]),
                                  one, tuple(params.laps))
        return out
    m = params.model()
    gaps = params.gap_policy()
    inputs = params.provenance.get("inputs") or []
    one = str(inputs[0].get("sha256") or "") if len(inputs) == 1 and isinstance(inputs[0], dict) else ""
    laps = tuple(int(v) for v in params.provenance.get("laps_used") or ())
    for c in corners:
        if c in params.corners:
            out[c] = Baseline(m, params.parameters(c), params.path, gaps, params.initial_state(c) or None, one, laps)
    return out


__all__ = ["Baseline", "baselines"]
