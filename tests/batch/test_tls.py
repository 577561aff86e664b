"""A Dask scheduler is trusted code execution, so batch and strategy can reach one over TLS: --tls-ca,
--tls-cert and --tls-key become Dask's ``Security`` of the client, checked before any work; and a real
TLS scheduler (certificates made with openssl) runs a task for such a client."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from tyrefit.batch.cluster import TlsFiles, open_client
from tyrefit.exceptions import TyrefitError

from .util import run_cli

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> dict[str, Path]:
    """A certificate authority and one certificate it signed for 127.0.0.1 (scheduler, worker and client)."""
    if shutil.which("openssl") is None:
        pytest.skip("needs openssl to make certificates")
    d = tmp_path_factory.mktemp("certs")
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]

    def openssl(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True)

    openssl("req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=tyrefit test CA")
    openssl("req", *ec, "-keyout", "node.key", "-out", "node.csr", "-subj", "/CN=127.0.0.1")
    (d / "san.ext").write_text("subjectAltName=IP:127.0.0.1\n")
    openssl("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out",
            "node.pem", "-days", "2", "-extfile", "san.ext")
    return {"ca": d / "ca.pem", "cert": d / "node.pem", "key": d / "node.key"}


class _Refused(OSError):
    pass


@pytest.fixture
def clients(monkeypatch):
    """``distributed.Client`` replaced by one that records its arguments and cannot connect."""
    import distributed

    seen: list[dict] = []

    def client(address, **kwargs):
        seen.append(dict(kwargs, address=address))
        raise _Refused("connection refused")

    monkeypatch.setattr(distributed, "Client", client)
    return seen


def _tls_args(certs) -> list[str]:
    return ["--tls-ca", str(certs["ca"]), "--tls-cert", str(certs["cert"]), "--tls-key", str(certs["key"])]


def _check_security(seen, certs, address):
    assert len(seen) == 1 and seen[0]["address"] == address
    sec = seen[0]["security"]
    assert (sec.tls_ca_file, sec.tls_client_cert, sec.tls_client_key) == (str(certs["ca"]), str(certs["cert"]),
                                                                          str(certs["key"]))
    assert sec.require_encryption is True


def test_batch_passes_the_certificates_to_the_client(certs, clients, tmp_path, capsys):
    address = "tls://127.0.0.1:9"
    code, _, err = run_cli(["batch", str(REPO / "telemetry" / "lap.csv"), "-o", str(tmp_path / "out"),
                            "--scheduler", address, *_tls_args(certs)], capsys)
    assert code == 2 and f"--scheduler {address}: cannot reach the Dask scheduler (connection refused)" in err
    assert "check that the certificates are the scheduler's" in err
    _check_security(clients, certs, address)


def test_strategy_passes_the_certificates_to_the_client(certs, clients, tmp_path, capsys):
    from tyrefit.model.constants import TABLE1

    corners = {c: {"parameters": {"p1": {"value": v["p1"]}, "p2": {"value": v["p2"]}, "p3": {"value": v["p3"]}},
                   "initial_state": {"tread_temp_C": 80.0, "carcass_temp_C": 80.0}} for c, v in TABLE1.items()}
    params = tmp_path / "p.yaml"
    params.write_text(yaml.safe_dump({"schema": {"name": "tyrefit.params", "version": 1},
                                      "model": {"name": "tread-carcass", "version": "2",
                                                "terms": ["friction", "convection", "track_conduction",
                                                          "tread_carcass", "deflection"]},
                                      "corners": corners, "provenance": {}}))
    address = "tls://127.0.0.1:9"
    code, _, err = run_cli(["strategy", "--params", str(params), "--race-laps", "10", "-o", str(tmp_path / "s"),
                            "--scheduler", address, *_tls_args(certs)], capsys)
    assert code == 2 and "cannot reach the Dask scheduler" in err, err
    _check_security(clients, certs, address)


@pytest.mark.parametrize("scheduler, tls, message", [
    (None, True, "--tls-ca/--tls-cert/--tls-key are for a --scheduler tls://HOST:PORT; a local cluster listens on "
                 "this machine only and needs none"),
    ("tcp://127.0.0.1:9", True, "--scheduler tcp://127.0.0.1:9: with TLS certificates give the scheduler's tls:// "
                                "address (a tcp:// scheduler is plain and unauthenticated)"),
    ("tls://127.0.0.1:9", False, "--scheduler tls://127.0.0.1:9: a TLS scheduler needs certificates: give --tls-ca, "
                                 "--tls-cert and --tls-key (or set distributed.comm.tls in the Dask configuration)"),
])
def test_certificates_and_address_must_fit_before_any_work(certs, clients, tmp_path, capsys, scheduler, tls,
                                                           message):
    args = ["batch", str(REPO / "telemetry" / "lap.csv"), "-o", str(tmp_path / "out")]
    args += ["--scheduler", scheduler] if scheduler else []
    code, _, err = run_cli(args + (_tls_args(certs) if tls else []), capsys)
    assert code == 2 and " ".join(err.split()) == f"error: {message}"
    assert clients == [] and not (tmp_path / "out").exists()


@pytest.mark.parametrize("ca, cert, key, message", [
    ("ca", None, None, "--tls-ca and --tls-cert go together"),
    ("ca", "cert", "{missing}", "--tls-key {missing}: no such file; give a PEM file"),
])
def test_tls_options_are_checked(certs, tmp_path, ca, cert, key, message):
    missing = str(tmp_path / "none.pem")
    pick = {"ca": str(certs["ca"]), "cert": str(certs["cert"]), None: None, "{missing}": missing}
    with pytest.raises(TyrefitError) as err:
        TlsFiles.from_options(pick[ca], pick[cert], pick[key])
    assert str(err.value).startswith(message.replace("{missing}", missing))


def test_a_real_tls_scheduler_runs_a_task(certs):
    from distributed import LocalCluster, Security

    node = dict(tls_ca_file=str(certs["ca"]), tls_scheduler_cert=str(certs["cert"]),
                tls_scheduler_key=str(certs["key"]), tls_worker_cert=str(certs["cert"]),
                tls_worker_key=str(certs["key"]), tls_client_cert=str(certs["cert"]),
                tls_client_key=str(certs["key"]), require_encryption=True)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tls://", host="127.0.0.1",
                      security=Security(**node), dashboard_address=":0") as cluster:
        assert cluster.scheduler_address.startswith("tls://127.0.0.1:")
        client, own = open_client(cluster.scheduler_address, None, True,
                                  TlsFiles(str(certs["ca"]), str(certs["cert"]), str(certs["key"])))
        try:
            assert own is None and client.submit(sum, [1, 2, 3]).result(timeout=30) == 6
        finally:
            client.close()
