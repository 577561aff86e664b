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
"""

from .channel_map import ChannelMap, list_presets, resolve_channel_map
from .inspect import inspect_file
from .loader import detect_format, load
from .schema import CHANNELS, CORNERS, Channel, column
from .telemetry import ChannelInfo, GapInfo, LapInfo, Telemetry, TelemetryMeta
from .writers import write_csv, write_mcap, write_motec_csv

__all__ = [
    "CHANNELS", "CORNERS", "Channel", "column", "Telemetry", "TelemetryMeta", "LapInfo", "ChannelInfo",
    "GapInfo", "load", "detect_format", "write_csv", "write_motec_csv", "write_mcap", "ChannelMap",
    "resolve_channel_map", "list_presets", "inspect_file",
]
