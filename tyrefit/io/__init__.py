"""Reading and writing lap telemetry (MCAP and CSV) in the canonical schema.

Public API
----------
``load(path, channel_map=None, *, grid_rate=None, ambient_temp=None, track_temp=None, inputs=MODEL_INPUTS)``
    read an MCAP or CSV file (format recognised from the content); ``inputs=DERIVE_INPUTS`` reads a
    file whose wheel inputs :mod:`tyrefit.vehicle.derive` is to estimate.
``write_csv``, ``write_motec_csv``, ``write_mcap``
    write canonical telemetry frames (used by the synthetic generator and tests).
``ChannelMap``, ``resolve_channel_map``, ``list_presets``
    channel maps (YAML) that say where each canonical channel is in a file.
``inspect_file``
    what ``tyrefit inspect`` shows, as a dict.
``Game``, ``register_game``
    the games (:mod:`tyrefit.io.games`): one module each, registering its readers and its captures.
"""

from .schema import CHANNELS, CORNERS, Channel, column

#: the rest of the API, imported on first use: the schema alone (what most modules need) stays light
_LAZY = {
    "ChannelMap": "channel_map", "list_presets": "channel_map", "resolve_channel_map": "channel_map",
    "inspect_file": "inspect", "detect_format": "loader", "load": "loader",
    "ChannelInfo": "telemetry", "GapInfo": "telemetry", "LapInfo": "telemetry", "Telemetry": "telemetry",
    "TelemetryMeta": "telemetry", "write_csv": "writers", "write_mcap": "writers", "write_motec_csv": "writers",
    "Game": "games", "register_game": "games",
}

__all__ = [
    "CHANNELS", "CORNERS", "Channel", "column", "Telemetry", "TelemetryMeta", "LapInfo", "ChannelInfo",
    "GapInfo", "load", "detect_format", "write_csv", "write_motec_csv", "write_mcap", "ChannelMap",
    "resolve_channel_map", "list_presets", "inspect_file", "Game", "register_game",
]


def __getattr__(name: str):
    import importlib

    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
