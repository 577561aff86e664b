"""The notebook runs end to end (fast mode): the mystery stint's library effect is found, and the effect outside
the library is discovered."""

import json
import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from tests.test_samples import MYSTERY_EFFECT

REPO = Path(__file__).resolve().parents[1]


# justified exception to warnings-as-errors: jupyter_client/zmq raise DeprecationWarnings of their own
# (datetime.utcnow, event-loop policies) while starting the kernel; tyrefit's code runs in the kernel
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_find_the_missing_effect_notebook(monkeypatch):
    monkeypatch.setenv("TYREFIT_FAST", "1")
    nb = nbformat.read(REPO / "notebooks" / "find_the_missing_effect.ipynb", as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(REPO / "notebooks")}})
    client.execute()
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    line = next(ln for ln in text.splitlines() if ln.startswith("SUMMARY "))
    summary = json.loads(line[len("SUMMARY "):])
    assert summary["best"] == MYSTERY_EFFECT
    assert summary["rmse_after"] < 0.6 < summary["rmse_before"]
    # a library effect: explained, living at positions on the lap, and rediscovered by the regression
    assert set(summary["verdicts"]) == {"explained"}, summary
    assert set(summary["regimes"]) == {"distance"}, summary
    assert all(summary["discovered"]), summary
    line = next(ln for ln in text.splitlines() if ln.startswith("UNKNOWN "))
    unknown = json.loads(line[len("UNKNOWN "):])
    assert all(v in ("partly_explained", "unexplained") for v in unknown["verdicts"]), unknown
    assert all(unknown["kept"]), unknown
    assert unknown["after"] < 0.6 < unknown["before"]
