"""MCAP files: :mod:`.reader` (``read_mcap``, the JSON, ROS 2 and protobuf topics of a recording),
:mod:`.scan` (the record scanner that also salvages a cut or damaged file), :mod:`.records` (the
binary records it parses) and :mod:`.writer` (the chunked writer behind :func:`tyrefit.io.write_mcap`)."""
