"""The notebook runs end to end (fast mode) and diagnoses the bundled mystery stint correctly."""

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
