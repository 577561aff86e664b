"""Reading and writing lap telemetry (MCAP and CSV) in the canonical schema."""

from .schema import CHANNELS, CORNERS, Channel, column
from .telemetry import ChannelInfo, LapInfo, Telemetry, TelemetryMeta

__all__ = ["CHANNELS", "CORNERS", "Channel", "column", "Telemetry", "TelemetryMeta", "LapInfo", "ChannelInfo"]
