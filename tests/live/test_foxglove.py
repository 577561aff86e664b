"""The Foxglove live server: a WebSocket client on localhost sees the typed estimate channels and receives them."""

import asyncio
import json
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import free_port

SCRIPT = Path(sys.executable).with_name("tyrefit")


async def _receive(port: int, topic: str, want: int, timeout: float) -> tuple[dict, list[dict]]:
    from websockets.asyncio.client import connect

    deadline = time.monotonic() + timeout
    while True:  # the server starts after the model is loaded
        try:
            ws = await connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=2)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)
    async with ws:
        channel, got = None, []
        while len(got) < want and time.monotonic() < deadline:
            msg = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(msg, str):
                doc = json.loads(msg)
                if doc.get("op") == "advertise":
                    for ch in doc["channels"]:
                        if ch["topic"] == topic:
                            channel = ch
                            await ws.send(json.dumps({"op": "subscribe",
                                                      "subscriptions": [{"id": 1, "channelId": ch["id"]}]}))
            elif msg[0] == 1:  # message data: opcode, subscription id, log time, payload
                sub, _log_time = struct.unpack_from("<IQ", msg, 1)
                assert sub == 1
                got.append(json.loads(msg[13:]))
        return channel, got


def test_a_websocket_client_receives_the_estimates(live_data, tmp_path):
    params, stint, _ = live_data
    port = free_port(__import__("socket").SOCK_STREAM)
    proc = subprocess.Popen([str(SCRIPT), "live", "replay", str(stint.capture), "--params", str(params), "--speed",
                             "5", "--foxglove", "--foxglove-port", str(port), "--no-dashboard",
                             "-o", str(tmp_path / "fox.mcap")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        channel, got = asyncio.run(_receive(port, "/live/RL/estimate", 20, timeout=60))
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert channel["encoding"] == "json" and channel["schemaName"] == "tyrefit.live.Estimate"
    schema = json.loads(channel["schema"])
    assert schema["properties"]["carcass"] == {"type": "number"}
    assert len(got) == 20 and all({"tread", "carcass", "carcass_sigma", "output"} <= set(m) for m in got)
    assert all(40 < m["carcass"] < 120 for m in got)


def test_a_foxglove_port_in_use_is_refused(live_data, tmp_path):
    import socket

    params, stint, _ = live_data
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = subprocess.run([str(SCRIPT), "live", "replay", str(stint.capture), "--params", str(params),
                               "--foxglove", "--foxglove-port", str(port), "--no-dashboard", "-o",
                               str(tmp_path / "x.mcap")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"error: cannot start the Foxglove server on 127.0.0.1:{port}")
    assert "Traceback" not in proc.stderr and not (tmp_path / "x.mcap").exists()


def test_without_foxglove_sdk_the_server_names_the_live_extra(live_data, tmp_path, monkeypatch, capsys):
    from tyrefit.cli import main

    params, stint, _ = live_data
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove now fails as if it were not installed
    with pytest.raises(SystemExit) as info:
        main(["live", "replay", str(stint.capture), "--params", str(params), "--foxglove", "--no-dashboard",
              "--speed", "0", "-o", str(tmp_path / "x.mcap")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "Traceback" not in err
    assert err.strip() == ("error: the live estimator's Foxglove server needs the optional package 'foxglove-sdk', "
                           "which is not installed; install it with: pip install 'tyrefit[live]'")
    assert not (tmp_path / "x.mcap").exists()
