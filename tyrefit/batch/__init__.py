"""Many recordings at once, on Dask: ``tyrefit batch`` (:func:`run_batch`) and the season trend
(:func:`trend`).

:mod:`.task` is the work of one task (load, fit, diagnose one recording), :mod:`.inputs` the path
expansion and the resume manifest, :mod:`.engine` the Dask driver and the results table, and
:mod:`.trend` the statistics across recordings.  docs/scale.md says how to run it on a cluster.
"""

import importlib

#: name -> submodule; imported on first use, so that ``tyrefit.batch.cluster`` (checked before any
#: work) does not import the Dask driver and the fitting machinery
_LAZY = {"RESULTS": "engine", "BatchResult": "engine", "run_batch": "engine", "write_table": "engine",
         "expand_inputs": "inputs", "TaskOptions": "task", "fit_recording": "task", "recording_metadata": "task",
         "Trend": "trend", "read_table": "table", "trend": "trend"}

__all__ = ["BatchResult", "RESULTS", "TaskOptions", "Trend", "expand_inputs", "fit_recording", "read_table",
           "recording_metadata", "run_batch", "trend", "write_table"]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = importlib.import_module(f"{__name__}.{_LAZY[name]}")
    # bind every name of that submodule here, over the submodule itself (``trend`` is the function)
    globals().update({n: getattr(module, n) for n, m in _LAZY.items() if m == _LAZY[name]})
    return globals()[name]
