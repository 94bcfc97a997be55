"""Foxglove live view and MCAP export (cpsnav.live, ``--live``, ``--mcap``).

A real WebSocket client speaking ``foxglove.websocket.v1`` (the ``websockets`` library) talks to
a running ``cpsnav sim --live``; the protobuf payloads are decoded with the schemas the server
advertises; the MCAP file is read back with the ``mcap`` library."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("foxglove", reason="needs the live extra: pip install 'cpsnav[live]'")
websockets = pytest.importorskip("websockets")

from cpsnav.cli import main  # noqa: E402
from cpsnav.config import CpsnavConfig, load_config  # noqa: E402
from cpsnav.live import FoxgloveSink, Pacer, parse_live_address  # noqa: E402

SMALL = "camera: {width: 160, height: 120}\n"
PER_TICK = ("/cpsnav/control", "/cpsnav/links")
PER_FRAME = ("/depth", "/cpsnav/mask", "/depth/annotations", "/cpsnav/guidance")
EVERY = PER_TICK + PER_FRAME + ("/tf", "/cpsnav/path", "/cpsnav/path_true", "/cpsnav/scene", "/cpsnav/events")


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(SMALL)
    return p


def _decoder(schema_name: str, encoding: str, data: bytes):
    """A function bytes -> dict for one channel, from its advertised schema."""
    if encoding == "protobuf":
        from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory

        fds = descriptor_pb2.FileDescriptorSet.FromString(data)
        pool = descriptor_pool.DescriptorPool()
        for f in fds.file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
        return lambda b: json_format.MessageToDict(cls.FromString(b), preserving_proto_field_name=True)
    assert encoding == "jsonschema", encoding
    json.loads(data)  # the schema itself is JSON
    return lambda b: json.loads(b)


# ------------------------------------------------------------------------------- unit
def test_parse_live_address():
    assert parse_live_address(None) == ("127.0.0.1", 8765)
    assert parse_live_address("") == ("127.0.0.1", 8765)
    assert parse_live_address("127.0.0.1:0") == ("127.0.0.1", 0)
    assert parse_live_address(":9000") == ("127.0.0.1", 9000)
    assert parse_live_address("9001") == ("127.0.0.1", 9001)
    assert parse_live_address("[::1]:8765") == ("::1", 8765)
    for bad in ("two_boxes", "host:x", "1:70000"):
        with pytest.raises(ValueError, match="--live"):
            parse_live_address(bad)


def test_pacer_waits_for_the_wall_clock():
    wall = [100.0]
    slept = []

    def sleep(s):
        slept.append(round(s, 6))
        wall[0] += s

    p = Pacer(2.0, clock=lambda: wall[0], sleep=sleep)
    rec = type("R", (), {})
    for t in (10.0, 10.5, 11.0):
        r = rec()
        r.t = t
        p.on_tick(r)
    assert slept == [0.25, 0.25]  # 0.5 s of run time at 2x real time
    with pytest.raises(ValueError):
        Pacer(0.0)


def test_full_queue_drops_and_counts_and_never_blocks_the_tick(tmp_path):
    """The worker is held; ticks beyond the queue's size are dropped (counted), on_tick returns."""
    from cpsnav.runtime import RunInfo, TickRecord

    sink = FoxgloveSink(mcap=tmp_path / "d.mcap", queue_size=2)
    gate = threading.Event()
    timed_out = []
    orig = sink._publish_tick

    def held(s):
        if not gate.wait(30.0):   # released only after all 20 ticks returned, unless a put blocked
            timed_out.append(s.k)
        orig(s)

    sink._publish_tick = held
    sink.on_start(RunInfo(0.0, CpsnavConfig(), 0, None, (0.0, 0.0, 0.0)))
    for k in range(1, 21):
        sink.on_tick(TickRecord(k * 0.1, k * 0.1, k, None, None, None, (0.0, 0.0)))
    gate.set()
    sink.close()
    assert not timed_out  # no on_tick waited for the held worker
    assert sink.dropped >= 17 and sink.published + sink.dropped == 20 and sink.error is None


# ------------------------------------------------------------------------------- MCAP
def test_mcap_has_every_channel_schema_and_count(tmp_path, capsys, cfg):
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    assert main(["sim", "--config", str(cfg), "--seconds", "1.5", "--json", "--mcap", str(path)]) == 0
    s = json.loads(capsys.readouterr().out)
    with open(path, "rb") as f:
        rd = make_reader(f)
        summ = rd.get_summary()
        counts = summ.statistics.channel_message_counts
        chans = {c.topic: (summ.schemas[c.schema_id], counts.get(i, 0)) for i, c in summ.channels.items()}
        assert set(chans) == set(EVERY)
        want = {"/depth": "foxglove.RawImage", "/cpsnav/mask": "foxglove.RawImage",
                "/depth/annotations": "foxglove.ImageAnnotations", "/tf": "foxglove.FrameTransform",
                "/cpsnav/path": "foxglove.PosesInFrame", "/cpsnav/scene": "foxglove.SceneUpdate",
                "/cpsnav/events": "foxglove.Log", "/cpsnav/control": "cpsnav.Control",
                "/cpsnav/guidance": "cpsnav.Guidance", "/cpsnav/links": "cpsnav.Links"}
        for topic, name in want.items():
            assert chans[topic][0].name == name
        ticks = s["ticks"]
        for topic in PER_TICK + PER_FRAME:  # lockstep renders a frame every tick; --mcap is lossless there
            assert chans[topic][1] == ticks, topic
        assert chans["/tf"][1] == 3 * ticks  # world->odom, odom->base_link, world->base_link_true
        assert chans["/cpsnav/events"][1] == 2  # start, end (no link losses)
        decoders = {}
        seen = {}
        f.seek(0)
        for schema, channel, msg in make_reader(f).iter_messages():
            dec = decoders.get(channel.topic)
            if dec is None:
                dec = decoders[channel.topic] = _decoder(schema.name, schema.encoding, schema.data)
            seen.setdefault(channel.topic, []).append((msg.log_time, dec(msg.data)))
    img = seen["/depth"][0][1]
    assert (img["width"], img["height"], img["encoding"]) == (160, 120, "16UC1")
    assert len(base64.b64decode(img["data"])) == 160 * 120 * 2
    ctl = [m for _, m in seen["/cpsnav/control"]]
    assert [c["k"] for c in ctl] == list(range(1, ticks + 1))
    # stamped with the run's clock: the log time is the tick time (sim seconds since the emulator's start)
    assert all(lt == round(m["t"] * 1e9) for lt, m in seen["/cpsnav/control"])
    assert ctl[-1]["t"] - ctl[0]["t"] == pytest.approx(s["sim_time_s"] - 1 / 30, abs=1e-6)
    scene = seen["/cpsnav/scene"][0][1]
    assert {e["id"] for e in scene["entities"]} >= {"obstacles", "goal", "bounds"}


def test_port_in_use_is_one_line_exit_1(capsys, cfg):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        rc = main(["sim", "--config", str(cfg), "--seconds", "1", "--live", f"127.0.0.1:{port}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and "in use" in err[0] and f"127.0.0.1:{port}" in err[0], err


def test_bad_live_arguments_are_one_line_exit_2(capsys, cfg):
    for argv in (["--live", "nohost:port"], ["--live-rate", "2"], ["--live", "--live-rate", "0"]):
        assert main(["sim", "--config", str(cfg), "--seconds", "1", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--live" in err[0], err


# ------------------------------------------------------------------------------- live
async def _clients(port: int, deadline: float, stall: bool):
    """A reading client (subscribes to every channel, keeps the first messages of each) and,
    with ``stall``, a second one that subscribes to everything and then never reads."""
    url = f"ws://127.0.0.1:{port}"
    # the protocol of the issue, foxglove.websocket.v1, is served by foxglove-sdk >= 0.x under its
    # new name foxglove.sdk.v1 (the same messages); a client offers both, the server picks one
    sub = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
    stalled = None
    async with websockets.connect(url, subprotocols=sub, max_size=None, open_timeout=10) as ws:
        assert ws.subprotocol in sub
        if stall:
            stalled = await websockets.connect(url, subprotocols=sub, max_size=None, max_queue=1)
        channels: dict[int, dict] = {}
        got: dict[str, list] = {}
        last_k = 0
        try:
            while time.monotonic() < deadline:
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
                except (asyncio.TimeoutError, websockets.ConnectionClosed):
                    break
                if isinstance(raw, str):
                    m = json.loads(raw)
                    if m.get("op") == "advertise":
                        new = [c for c in m["channels"] if c["id"] not in channels]
                        for c in new:
                            channels[c["id"]] = c
                        subs = [{"id": c["id"], "channelId": c["id"]} for c in new]
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        if stalled is not None:
                            await stalled.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    continue
                if raw[0] != 0x01:  # message data
                    continue
                sub_id, ts = struct.unpack_from("<IQ", raw, 1)
                c = channels[sub_id]
                lst = got.setdefault(c["topic"], [])
                if c["topic"] in ("/tf", "/cpsnav/control", "/cpsnav/events") or len(lst) < 2:
                    lst.append((ts, raw[13:]))
                if c["topic"] == "/cpsnav/control":
                    last_k = max(last_k, json.loads(raw[13:])["k"])
        finally:
            if stalled is not None:
                stalled.transport.abort()
    return channels, got, last_k


def _decode_all(channels, got):
    out = {}
    for c in channels.values():
        if c["topic"] not in got:
            continue
        schema = c["schema"]
        data = base64.b64decode(schema) if c.get("schemaEncoding") == "protobuf" else schema.encode()
        dec = _decoder(c["schemaName"], c.get("schemaEncoding") or "jsonschema", data)
        out[c["topic"]] = [(ts, dec(b)) for ts, b in got[c["topic"]]]
    return out


def test_live_client_sees_every_channel_and_the_sims_poses_while_another_stalls(tmp_path, cfg):
    """``cpsnav sim --live`` (paced to real time) with two clients: one reads and decodes every
    advertised channel, the other subscribes to everything and never reads. The reading client
    gets messages to the end of the run, its poses are the lockstep trace's, and the summary is
    the one of the same run without a viewer."""
    from hil.lockstep import simulate

    seconds = 3.0
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "cpsnav", "sim", "--config", str(cfg), "--seconds", str(seconds),
                             "--json", "--live", "127.0.0.1:0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        port = None
        t_end = time.monotonic() + 30
        while port is None and time.monotonic() < t_end:
            line = proc.stderr.readline()
            if not line:
                break
            if "live view on ws://" in line:
                port = int(line.split("ws://", 1)[1].split()[0].rsplit(":", 1)[1])
        assert port is not None, "no live address printed"
        channels, got, last_k = asyncio.run(_clients(port, time.monotonic() + 40, stall=True))
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    live = json.loads(out)
    topics = {c["topic"] for c in channels.values()}
    assert topics == set(EVERY)
    msgs = _decode_all(channels, got)
    assert set(msgs) == set(EVERY), (set(EVERY) - set(msgs), err)
    # the reading client saw the run to its end although the other client never read (ticks the
    # worker could not keep up with on a loaded machine are dropped and counted, but the end event
    # is always published)
    ended = [m["message"] for _, m in msgs["/cpsnav/events"] if m["message"].startswith("run ended")]
    assert len(ended) == 1 and f"{live['ticks']} ticks" in ended[0], (ended, err)
    assert last_k >= 0.5 * live["ticks"], err
    # the same run without a viewer: identical summary, and the poses on /tf are its trace
    ref = simulate(load_config(cfg), None, seed=live["seed"], seconds=seconds)
    a, b = dict(live), ref.summary.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == json.loads(json.dumps(b))
    ctl = {ts: json.loads(b)["k"] for ts, b in got["/cpsnav/control"]}
    tr = ref.trace
    n = 0
    for ts, m in msgs["/tf"]:
        k = ctl.get(ts)
        if k is None:
            continue
        x, y = m["translation"].get("x", 0.0), m["translation"].get("y", 0.0)
        if m["child_frame_id"] == "base_link":
            assert (x, y) == pytest.approx((tr.odo_x[k - 1], tr.odo_y[k - 1]), abs=1e-9)
            n += 1
        elif m["child_frame_id"] == "base_link_true":
            assert (x, y) == pytest.approx((tr.x[k - 1], tr.y[k - 1]), abs=1e-9)
            n += 1
    assert n >= 20, err


def test_layout_panels_use_the_sinks_topics_and_fields():
    """docs/foxglove-layout.json names only topics the sink publishes, and plot fields its schemas have."""
    from pathlib import Path

    from cpsnav import live

    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json").read_text())
    fields = {"/cpsnav/control": live._CONTROL_FIELDS, "/cpsnav/guidance": live._GUIDANCE_FIELDS,
              "/cpsnav/links": live._LINK_FIELDS}
    used = set()
    for cfg in layout["configById"].values():
        for p in cfg.get("paths", ()):
            topic, field = p["value"].split(".", 1)
            assert field in fields[topic], p["value"]
            used.add(topic)
        im = cfg.get("imageMode", {})
        used.update([im["imageTopic"], *im.get("annotations", {})] if im else [])
        used.update(cfg.get("topics", {}))
        if "topicToRender" in cfg:
            used.add(cfg["topicToRender"])
    assert used <= set(live.TOPICS) and used >= set(EVERY) - {"/tf"}
