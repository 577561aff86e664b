"""Data files shipped with tyrefit (air properties, tracks)."""
