"""Convert the F1 25 race-start capture of f1-packets' test data into a tyrefit capture (run once).

    pip download f1-packets==2026.1.1 --no-binary :all: --no-deps && tar xzf f1_packets-2026.1.1.tar.gz
    python scripts/convert_f1_capture.py f1_packets-2026.1.1/test/packets.pickle telemetry/f1_25_race_start.mcap

The pickle (MIT, (c) Gabriele N. Tornetta) holds the first 1,000 packets of each type of about 20 s of
an F1 25 race start, as raw UDP datagrams grouped by packet type.  It is read with an unpickler that
builds only plain containers and bytes (a pickle can run code; this one cannot).  Only the packet
types tyrefit reads are kept (motion ex, car telemetry, lap data, session), in the order of their
session time, each with that time as its log time: exactly what ``tyrefit record f1`` would have
written had it listened to that session.
"""

from __future__ import annotations

import argparse
import pickle
import struct
from pathlib import Path

KEPT = {"PacketMotionExData", "PacketCarTelemetryData", "PacketLapData", "PacketSessionData"}
SESSION_TIME = struct.Struct("<f")
SESSION_TIME_OFFSET = 15  # after format u16, year, major, minor, version, id (u8 each), session uid u64


class PlainUnpickler(pickle.Unpickler):
    """Builds dicts, lists and bytes only; any other class in the stream is refused."""

    ALLOWED = {("collections", "defaultdict"), ("builtins", "list"), ("builtins", "dict"), ("builtins", "bytes")}

    def find_class(self, module: str, name: str):
        if (module, name) in self.ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refused {module}.{name}: only plain containers and bytes are read")


def main() -> None:
    from tyrefit.io.games.f1_capture import write_capture

    ap = argparse.ArgumentParser()
    ap.add_argument("pickle", type=Path)
    ap.add_argument("output", type=Path)
    args = ap.parse_args()
    with open(args.pickle, "rb") as fh:
        groups = PlainUnpickler(fh).load()
    datagrams = []
    for kind, packets in groups.items():
        if kind not in KEPT:
            continue
        for p in packets:
            if not isinstance(p, bytes):
                raise SystemExit(f"{kind}: expected raw datagrams (bytes), found {type(p).__name__}")
            t = SESSION_TIME.unpack_from(p, SESSION_TIME_OFFSET)[0]
            datagrams.append((t, p))
    datagrams.sort(key=lambda tp: tp[0])
    t0 = datagrams[0][0]
    path = write_capture(args.output, [(int(round((t - t0) * 1e9)), p) for t, p in datagrams],
                         {"source": "f1-packets 2026.1.1 test/packets.pickle (MIT)",
                          "game": "F1 25", "kept": ", ".join(sorted(KEPT))})
    print(f"{len(datagrams)} datagrams -> {path} ({path.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
