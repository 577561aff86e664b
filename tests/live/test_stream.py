"""The F1 stream decoder: bad packets of every kind are counted and dropped while good ones go on; another car,
a second game, a restart, late, repeated and dropped frames are handled and said."""

import numpy as np
import pandas as pd
import pytest
from f1.packets import PacketHeader

from tyrefit.live.emulate import f1_datagrams
from tyrefit.live.f1stream import F1Stream
from tyrefit.live.frames import StreamLog


def _rows(n=20, t0=0.0):
    t = t0 + np.arange(n) * 0.05
    d = {"time": t, "lap": np.ones(n), "distance": 10.0 * np.arange(n), "speed": np.full(n, 50.0),
         "ambient_temp": 21.0, "track_temp": 33.0}
    for k, c in enumerate(("FL", "FR", "RL", "RR")):
        for base, v in (("fx", 100.0), ("fy", -200.0), ("fz", 3000.0), ("slip_angle", 0.01), ("slip_ratio", 0.02)):
            d[f"{base}_{c}"] = np.full(n, v * (k + 1))
        d[f"tread_temp_{c}"] = np.full(n, 80.0 + k)
    return pd.DataFrame(d)


def _feed(stream, datagrams):
    frames = []
    for d in datagrams:
        frames += stream.feed(d)
    return frames + stream.flush()


def _packets(**kw):
    return [d for _, d in f1_datagrams(_rows(**{k: v for k, v in kw.items() if k in ("n", "t0")}),
                                       **{k: v for k, v in kw.items() if k not in ("n", "t0")})]


def test_a_clean_stream_gives_one_frame_a_sample_with_its_values():
    stream = F1Stream()
    frames = _feed(stream, _packets())
    assert len(frames) == 20 and not stream.log.first
    f = frames[3]
    assert f.t == pytest.approx(0.15) and f.lap == 1 and f.distance == pytest.approx(30.0)
    assert f.channels["fx_FL"] == pytest.approx(100.0) and f.channels["fz_RR"] == pytest.approx(12000.0)
    assert f.channels["wheel_vx_RL"] == pytest.approx(50.0) and f.channels["slip_angle_FR"] == pytest.approx(0.02)
    assert f.readings == {"FL": 80.0, "FR": 81.0, "RL": 82.0, "RR": 83.0}
    assert f.channels["ambient_temp"] == 21.0 and f.channels["track_temp"] == 33.0


def _bad(kind):
    good = _packets(n=5)
    motion = good[1]
    if kind == "malformed":
        return b"\x01\x02\x03"
    if kind == "truncated":
        return motion[:200]
    if kind == "oversized":
        return motion + b"\x00" * 40
    if kind == "foreign":  # a Forza "Dash" datagram: 331 bytes, no F1 header
        return np.random.default_rng(0).integers(0, 255, 331, dtype=np.uint8).tobytes()
    return _packets(n=5, fmt=2024)[1]


@pytest.mark.parametrize("kind, message", [
    ("malformed", "datagram(s) of 3 bytes, shorter than an F1 packet header, dropped"),
    ("truncated", "truncated packet(s) (id 13: 200 bytes, not 273) dropped"),
    ("oversized", "oversized packet(s) (id 13: 313 bytes, not 273) dropped"),
    ("foreign", "datagram(s) that are not F1 packets (another game on this port?) dropped"),
    ("format 2024", "packets in the F1 game's format 2024 dropped: this tyrefit reads format 2026; set the game's "
                    "UDP format to 2026 (f1-packets 2024.1.0 reads 2024)"),
])
def test_bad_packets_are_counted_and_the_stream_goes_on(kind, message):
    said = []
    stream = F1Stream(StreamLog(said.append))
    good = _packets()
    bad = _bad(kind)
    frames = _feed(stream, good[:30] + [bad] * 3 + good[30:])
    assert len(frames) == 20
    assert said == [message] and stream.log.counts[kind] == 3


def test_another_car_and_a_second_game_are_dropped():
    stream = F1Stream()
    frames = _feed(stream, _packets(n=10) + _packets(n=5, t0=0.5, player=7) + _packets(n=10, t0=0.5))
    assert len(frames) == 20 and stream.log.counts["second car"] > 0
    # a new session restarts; the old one's packets afterwards are a second game
    stream = F1Stream()
    frames = _feed(stream, _packets(n=10) + _packets(n=10, session_uid=9) + _packets(n=3, t0=0.5))
    assert [f.restart for f in frames].count(True) == 1 and frames[10].restart
    assert stream.log.counts["restart"] == 1 and stream.log.counts["second game"] > 0


def test_late_repeated_and_missing_frames_are_said():
    good = _packets(n=20)
    frames_of, i = [], 0
    for k in range(20):  # car telemetry, motion ex, lap data; a session packet every 10th frame
        n = 4 if k % 10 == 0 else 3
        frames_of.append(good[i:i + n])
        i += n
    order = frames_of[:5] + [frames_of[3]] + frames_of[5:8] + frames_of[12:]  # one late, four missing
    stream = F1Stream()
    frames = _feed(stream, [d for f in order for d in f])
    assert len(frames) == 16
    assert stream.log.counts["late"] == 3          # the late frame's three packets
    assert stream.log.counts["dropped"] == 4       # by frame number
    assert all(b.t > a.t for a, b in zip(frames, frames[1:]))


def test_header_is_the_pinned_release():
    assert PacketHeader.from_buffer_copy(_packets(n=1)[0]).packet_format == 2026
