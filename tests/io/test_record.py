"""tyrefit record over real UDP on the loopback: --from keeps the game's machine only (datagrams from another
source address are dropped and counted), the first line names the interfaces, --seconds ends the recording.

127.0.0.2 is a loopback address on Linux (all of 127.0.0.0/8 is routed to lo), so a sender bound to it is a
second machine as far as the recorder can tell.  Every loop is bounded and every recording stops by itself.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tyrefit.io.games import forza
from tyrefit.io.games.capture import PacketScanner, RecorderError, check_port, ipv4_address, record

SCRIPT = Path(sys.executable).with_name("tyrefit")
GAME, OTHER = "127.0.0.1", "127.0.0.2"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((GAME, 0))
        return s.getsockname()[1]


def _send(port: int, source: str, payloads: list[bytes]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((source, 0))
        for p in payloads:
            s.sendto(p, (GAME, port))


def _stored(path: Path) -> list[bytes]:
    scan = PacketScanner(path, forza.ENCODING)
    scan.run()
    return scan.payloads


def test_datagrams_from_another_address_are_dropped_and_counted(tmp_path):
    port = _free_port()
    ready = threading.Event()
    game = [b"game %d" % i for i in range(5)]
    other = [b"other %d" % i for i in range(7)]
    deadline = time.monotonic() + 10.0
    heard, written = [], [0]

    def sender():
        ready.wait(5.0)
        _send(port, OTHER, other)
        _send(port, GAME, game)

    t = threading.Thread(target=sender)
    t.start()
    res = record(tmp_path / "c.mcap", forza.FORMAT, port, GAME, allow_from=GAME, timeout=0.05,
                 on_listening=lambda where: (heard.append(where), ready.set()),
                 stop=lambda: time.monotonic() > deadline or written[0] >= len(game),
                 on_packet=lambda k: written.__setitem__(0, k))
    t.join(5.0)
    assert heard == ["127.0.0.1 (lo)"]
    assert res.written == 5 and res.dropped == 7 and res.dropped_from == (OTHER,)
    assert _stored(tmp_path / "c.mcap") == game


def test_the_command_names_its_interfaces_and_stops_by_itself(tmp_path):
    port = _free_port()
    out = tmp_path / "c.mcap"
    proc = subprocess.Popen([str(SCRIPT), "record", "forza", "-o", str(out), "--port", str(port), "--host", GAME,
                             "--from", GAME, "--seconds", "4"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "COLUMNS": "200", "PYTHONUNBUFFERED": "1"})
    try:
        first = proc.stdout.readline()
        _send(port, OTHER, [b"x"] * 3)
        _send(port, GAME, [b"y"] * 2)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert first.strip() == f"listening on UDP port {port} on 127.0.0.1 (lo), from 127.0.0.1 only"
    assert proc.returncode == 0, stderr
    assert "3 datagram(s) from other senders than 127.0.0.1 dropped (from 127.0.0.2)" in " ".join(stderr.split())
    assert f"2 packet(s) written to {out}" in stdout
    assert _stored(out) == [b"y", b"y"]


@pytest.mark.parametrize("port", [0, -1, 65536, 70000, True])
def test_ports_outside_1_to_65535_are_refused(port):
    with pytest.raises(RecorderError, match=r"give the UDP port the game sends to, from 1 to 65535"):
        check_port(port)


def test_addresses_are_checked():
    assert ipv4_address("127.0.0.1", "--from") == "127.0.0.1"
    assert ipv4_address("localhost", "--from") == "127.0.0.1"
    for bad in ("256.1.1.1", "1.2.3", "::1", ""):
        with pytest.raises(RecorderError, match=f"--from {bad!r} is not a valid IPv4 address"):
            ipv4_address(bad, "--from")
