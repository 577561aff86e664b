"""Many recordings at once, on Dask: ``tyrefit batch`` (:func:`run_batch`) and the season trend
(:func:`trend`).

:mod:`.task` is the work of one task (load, fit, diagnose one recording), :mod:`.inputs` the path
expansion and the resume manifest, :mod:`.engine` the Dask driver and the results table, and
:mod:`.trend` the statistics across recordings.  docs/scale.md says how to run it on a cluster.
"""

from .engine import RESULTS, BatchResult, run_batch, write_table
from .inputs import expand_inputs
from .task import TaskOptions, fit_recording, recording_metadata
from .table import read_table
from .trend import Trend, trend

__all__ = ["BatchResult", "RESULTS", "TaskOptions", "Trend", "expand_inputs", "fit_recording", "read_table",
           "recording_metadata", "run_batch", "trend", "write_table"]
