"""tyrefit batch on a real Dask cluster: a `dask scheduler` and `dask worker` processes on localhost.

The console script runs the batch against the cluster; its table must equal the same batch run in
process.  A worker killed in mid-batch must not lose a recording, duplicate one, or leave a results
file half-written.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tyrefit.batch import run_batch
from tyrefit.io.schema import CORNERS

from .util import Cluster

TYREFIT = Path(sys.executable).with_name("tyrefit")
#: columns that depend on where and when a task ran, not on what it computed
VOLATILE = ["seconds"]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Eight 1-lap recordings (two synthetic stints, each written under four dates) and one bad file."""
    from tyrefit.synth.generator import generate

    root = tmp_path_factory.mktemp("cluster_in")
    for seed in (41, 42):
        syn = generate(1, seed=seed)
        for day in range(1, 5):
            syn.write(root / f"s{seed}_d{day}.mcap", truth_file=False, provenance={"date": f"2026-04-0{day}"})
    (root / "broken.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 100)
    return root


def _cli(args, timeout=300):
    return subprocess.run([str(TYREFIT), *args], capture_output=True, text=True, timeout=timeout)


def _sorted(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=VOLATILE).sort_values(["path", "corner"]).reset_index(drop=True)


def test_cluster_batch_equals_in_process_batch(recordings, tmp_path):
    files = [str(p) for p in sorted(recordings.glob("s41_*"))[:2]] + [str(recordings / "s42_d1.mcap"),
                                                                      str(recordings / "broken.mcap")]
    with Cluster(2, tmp_path) as cluster:
        done = _cli(["batch", *files, "-o", str(tmp_path / "cluster"), "--scheduler", cluster.address,
                     "--workers", "2"])
    assert done.returncode == 1, done.stderr  # the broken file failed, and said so
    assert "Traceback" not in done.stdout + done.stderr and cluster.address in done.stdout
    local = run_batch(files, tmp_path / "local", workers=1, processes=False)
    remote = pd.read_parquet(tmp_path / "cluster" / "results.parquet")
    assert local.failed == 1 and len(remote) == 3 * 4 + 1
    pd.testing.assert_frame_equal(_sorted(remote), _sorted(pd.read_parquet(tmp_path / "local" / "results.parquet")),
                                  check_exact=False, rtol=1e-9)
    assert (remote[remote["recording"] != "broken.mcap"]["status"] == "ok").all()
    for f in files[:3]:
        a = (tmp_path / "cluster" / "params" / f"{Path(f).name}.params.yaml").read_text().splitlines()
        b = (tmp_path / "local" / "params" / f"{Path(f).name}.params.yaml").read_text().splitlines()
        assert [x for x in a if "utc:" not in x] == [x for x in b if "utc:" not in x]


def _wait_until_busy(cluster, name: str, out: Path, proc, timeout: float = 120.0) -> list[str]:
    """The keys worker ``name`` is processing, once a first recording is done and it runs another one."""
    from distributed import Client

    with Client(cluster.address, timeout="30s") as client:
        end = time.monotonic() + timeout
        while time.monotonic() < end and proc.poll() is None:
            if list((out / "params").glob("*.yaml")):
                names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
                keys = [k for a, ks in client.processing().items() if names.get(a) == name for k in ks]
                if keys:
                    return keys
            time.sleep(0.05)
    return []


def test_killed_worker_loses_no_recording(recordings, tmp_path):
    out = tmp_path / "out"
    with Cluster(2, tmp_path) as cluster:
        proc = subprocess.Popen([str(TYREFIT), "batch", str(recordings), "-o", str(out), "--scheduler",
                                 cluster.address, "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        try:
            busy = _wait_until_busy(cluster, "w0", out, proc)
            cluster.kill_worker(0)  # while it runs a task: that task must be run again elsewhere
            assert busy and proc.poll() is None and not (out / "results.parquet").exists()
            stdout, stderr = proc.communicate(timeout=240)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == 1, stderr  # broken.mcap only
    df = pd.read_parquet(out / "results.parquet")
    names = sorted(p.name for p in recordings.glob("*.mcap"))
    assert sorted(df["recording"].unique()) == names
    good = df[df["recording"] != "broken.mcap"]
    assert (good["status"] == "ok").all() and not good.duplicated(["path", "corner"]).any()
    assert sorted(good.groupby("recording")["corner"].apply(sorted).apply(tuple).unique()) == [tuple(CORNERS)]
    assert len(df[df["recording"] == "broken.mcap"]) == 1
    csv = pd.read_csv(out / "results.csv")  # complete, and the same table
    assert len(csv) == len(df) and np.allclose(csv["p1"], df["p1"], equal_nan=True)
    # the same stint under other dates fits to the same values, whichever worker ran it
    for seed in (41, 42):
        p1 = good[good["recording"].str.startswith(f"s{seed}_")].groupby("corner")["p1"]
        assert (p1.max() - p1.min()).max() < 1e-9
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]


def test_strategy_on_the_cluster_equals_the_local_strategy(tmp_path):
    """tyrefit strategy --scheduler: the stints are solved by the cluster's workers, and the plan and
    stint times equal those of the same strategy on a local cluster."""
    import yaml

    from tyrefit import params
    from tyrefit.fitting import fit
    from tyrefit.io import load
    from tyrefit.synth.generator import generate

    generate(1, seed=0).write(tmp_path / "stint.mcap", truth_file=False)
    params.write(fit(load(tmp_path / "stint.mcap")), tmp_path / "fitted.yaml")
    args = ["strategy", "--params", str(tmp_path / "fitted.yaml"), "--race-laps", "3", "--compound", "supersoft",
            "--grid", "50", "--wear-scale", "4", "--max-stops", "1", "--pit-loss", "3"]
    with Cluster(1, tmp_path) as cluster:
        remote = _cli([*args, "--scheduler", cluster.address, "--workers", "1", "-o", str(tmp_path / "remote")])
    assert remote.returncode == 0, remote.stderr
    local = _cli([*args, "--workers", "1", "-o", str(tmp_path / "local")])
    assert local.returncode == 0, local.stderr
    a, b = (yaml.safe_load((tmp_path / d / "strategy.yaml").read_text()) for d in ("remote", "local"))
    assert a["best"]["stints"] == b["best"]["stints"]
    assert a["best"]["race_time_s"] == pytest.approx(b["best"]["race_time_s"], abs=1e-6)
    assert a["stint_search"]["solved"] == b["stint_search"]["solved"]
    assert a["stint_search"]["workers"] == 1 and "Traceback" not in remote.stderr
    sa = pd.read_csv(tmp_path / "remote" / "stints.csv")
    sb = pd.read_csv(tmp_path / "local" / "stints.csv")
    np.testing.assert_allclose(sa["stint_time_s"], sb["stint_time_s"], atol=1e-6)
