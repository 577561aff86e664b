"""CSV text: :mod:`.reader` (canonical and MoTeC i2 CSV into raw channels) and :mod:`.text` (the
bounded line scan, encodings and the messages that name a column or a line)."""
