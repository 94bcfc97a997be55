"""Foxglove live view and MCAP export (cpsnav.live, ``--live``, ``--mcap``).

A real WebSocket client speaking ``foxglove.websocket.v1`` (the ``websockets`` library) talks to
a running ``cpsnav sim --live``; the protobuf payloads are decoded with the schemas the server
advertises; the MCAP file is read back with the ``mcap`` library."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time

import pytest

pytest.importorskip("foxglove", reason="needs the live extra: pip install 'cpsnav[live]'")
websockets = pytest.importorskip("websockets")

import hil  # noqa: E402,F401 - emu://
from cpsnav.cli import main  # noqa: E402
from cpsnav.config import CpsnavConfig, load_config  # noqa: E402
from cpsnav.live import FoxgloveSink, Pacer, parse_live_address  # noqa: E402
from _poll import wait_until  # noqa: E402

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


def _ticks(n, t0=0.0):
    from cpsnav.runtime import TickRecord

    return [TickRecord(t0 + k * 0.1, k * 0.1, k, None, None, None, (0.0, 0.0)) for k in range(1, n + 1)]


def test_full_queue_drops_and_counts_and_never_blocks_the_tick(tmp_path):
    """The serialising process is stopped (SIGSTOP): once its pipe is full (``queue_size`` x 4
    KiB, here 8 KiB) the ticks are dropped and counted, every on_tick returns at once; resumed,
    it publishes what the pipe held."""
    from cpsnav.runtime import RunInfo

    sink = FoxgloveSink(mcap=tmp_path / "d.mcap", queue_size=2)
    sink.on_start(RunInfo(0.0, CpsnavConfig(), 0, None, (0.0, 0.0, 0.0)))
    os.kill(sink.pid, signal.SIGSTOP)
    try:
        t0 = time.thread_time()
        for rec in _ticks(200):
            sink.on_tick(rec)
        cpu = time.thread_time() - t0
    finally:
        os.kill(sink.pid, signal.SIGCONT)
    sink.close()
    assert sink.dropped >= 150 and sink.published + sink.dropped == 200 and sink.error is None
    assert cpu < 1.0  # 200 writes that never waited (CPU time of this thread)


def test_a_killed_process_drops_ticks_and_is_reported(tmp_path):
    """The serialising process dies mid-run: the ticks go on (dropped, counted), close reports it."""
    from cpsnav.runtime import RunInfo

    sink = FoxgloveSink(mcap=tmp_path / "d.mcap", queue_size=2)
    sink.on_start(RunInfo(0.0, CpsnavConfig(), 0, None, (0.0, 0.0, 0.0)))
    os.kill(sink.pid, signal.SIGKILL)
    sink._proc.join(30)   # gone (its end of the pipe closed)
    assert not sink._proc.is_alive()
    for rec in _ticks(10):
        sink.on_tick(rec)
    sink.close()
    assert sink.dropped == 10
    assert sink.error is not None and "ended early" in sink.error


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
    # the diagnostics reach the plots: desired, commanded and SMC surfaces on the tracking ticks
    track = [c for c in ctl if c["reason"] == "track"]
    assert track and all(c[f] is not None for c in track for f in ("v_d", "omega_d", "v_c", "s1", "s2", "xe"))
    guid = [m for _, m in seen["/cpsnav/guidance"]]
    assert all(g["regime"] in ("open", "facing", "narrow", "invalid") and g["xc_n"] is not None for g in guid)
    # stamped with the run's clock: the log time is the tick time (sim seconds since the emulator's start)
    assert all(lt == round(m["t"] * 1e9) for lt, m in seen["/cpsnav/control"])
    assert ctl[-1]["t"] - ctl[0]["t"] == pytest.approx(s["sim_time_s"] - 1 / 30, abs=1e-6)
    scene = seen["/cpsnav/scene"][0][1]
    assert {e["id"] for e in scene["entities"]} >= {"obstacles", "goal", "bounds"}


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A short lockstep recording (two_boxes, 160x120) for the replay tests."""
    d = tmp_path_factory.mktemp("rec")
    c = d / "c.yaml"
    c.write_text(SMALL)
    bag = d / "run.bag"
    assert main(["sim", "--config", str(c), "--seconds", "1.5", "--record", str(bag)]) == 0
    return bag


@pytest.mark.parametrize("command", ["sim", "run", "replay"])
def test_port_in_use_is_one_line_exit_1(capsys, cfg, command, request):
    argv = {"sim": ["sim", "--config", str(cfg), "--seconds", "1"],
            "run": ["run", "--config", str(cfg), "--port", "emu://", "--depth", "sim:builtin:empty", "--seconds", "1",
                    "--quiet"],
            "replay": ["replay", str(request.getfixturevalue("recording") if command == "replay" else "")]}[command]
    capsys.readouterr()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        rc = main([*argv, "--live", f"127.0.0.1:{port}"])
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
    # the client offers the issue's foxglove.websocket.v1 and its new name foxglove.sdk.v1, as the
    # Foxglove app does; the SDK 0.30 server picks foxglove.sdk.v1 (the only one it speaks:
    # test_the_sdk_refuses_a_client_offering_only_foxglove_websocket_v1, docs/live.md)
    sub = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
    stalled = None
    async with websockets.connect(url, subprotocols=sub, max_size=None, open_timeout=20) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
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
                if c["topic"] == "/cpsnav/events" and b"run ended" in raw:
                    break   # the last message of a run: leaving lets the server stop at once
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


def _live_cli(argv: list, *, stall: bool = False, timeout_s: float = 60.0):
    """``python -m cpsnav ARGV --live 127.0.0.1:0`` with the clients of :func:`_clients`
    connected as soon as it prints its address; returns (proc, stdout, stderr, channels, got,
    last_k)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "cpsnav", *map(str, argv), "--live", "127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        port = None
        head = []
        t_end = time.monotonic() + timeout_s
        while port is None and time.monotonic() < t_end:
            line = proc.stderr.readline()
            if not line:
                break
            head.append(line)
            if "live view on ws://" in line:
                port = int(line.split("ws://", 1)[1].split()[0].rsplit(":", 1)[1])
        assert port is not None, f"no live address printed: {head}"
        channels, got, last_k = asyncio.run(_clients(port, time.monotonic() + timeout_s, stall=stall))
        out, err = proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc, out, "".join(head) + err, channels, got, last_k


def test_live_client_sees_every_channel_and_the_sims_poses_while_another_stalls(tmp_path, cfg):
    """``cpsnav sim --live`` (paced to real time) with two clients: one reads and decodes every
    advertised channel, the other subscribes to everything and never reads. The reading client
    gets messages to the end of the run, its poses are the lockstep trace's, and the summary is
    the one of the same run without a viewer."""
    from hil.lockstep import simulate

    seconds = 3.0
    proc, out, err, channels, got, last_k = _live_cli(["sim", "--config", cfg, "--seconds", seconds, "--json"],
                                                      stall=True)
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


def _one_of_each(channels, got, err, want):
    """Every advertised channel is one of ``want``, and a message of each was decoded."""
    topics = {c["topic"] for c in channels.values()}
    assert topics == set(want), (topics ^ set(want), err)
    msgs = _decode_all(channels, got)
    assert set(msgs) == set(want), (set(want) - set(msgs), err)
    return msgs


def test_run_live_against_the_emulator(cfg):
    """``cpsnav run --live`` (emu:// robot, sim: depth, a goal): a client decodes a message of
    every advertised channel; the scene holds the goal in the odometry frame; the poses are
    odometry (no true pose on a robot)."""
    proc, out, err, channels, got, _ = _live_cli(
        ["run", "--config", cfg, "--port", "emu://", "--depth", "sim:builtin:two_boxes?realtime=1",
         "--goal", "3,0", "--seconds", "2", "--quiet"])
    assert proc.returncode == 0, err
    msgs = _one_of_each(channels, got, err, set(EVERY) - {"/cpsnav/path_true"})
    assert {m["child_frame_id"] for _, m in msgs["/tf"]} == {"base_link"}
    scene = msgs["/cpsnav/scene"][-1][1]
    goal = [e for e in scene["entities"] if e["id"] == "goal"]
    assert goal and goal[0]["frame_id"] == "odom" and goal[0]["cylinders"][0]["pose"]["position"]["x"] == 3.0
    img = msgs["/depth"][0][1]
    assert len(base64.b64decode(img["data"])) == img["width"] * img["height"] * 2 > 0
    assert "foxglove (live" in err and "ticks published" in err


def test_replay_live_shows_the_recorded_world(recording):
    """``cpsnav replay --live`` of a sim recording: every advertised channel decodes; the scene
    holds the recorded world's obstacles and goal, in the world frame (world → odom identity)."""
    proc, out, err, channels, got, _ = _live_cli(["replay", recording, "--json"])
    assert proc.returncode == 0, err
    assert json.loads(out)["identical"] is True
    msgs = _one_of_each(channels, got, err, set(EVERY) - {"/cpsnav/path_true"})
    scene = msgs["/cpsnav/scene"][-1][1]
    ids = {e["id"]: e for e in scene["entities"]}
    assert {"obstacles", "goal", "bounds"} <= set(ids) and ids["obstacles"]["frame_id"] == "world"
    assert len(ids["obstacles"]["cubes"]) >= 2   # two_boxes
    assert ("world", "odom") in {(m["parent_frame_id"], m["child_frame_id"]) for _, m in msgs["/tf"]}


def test_realtime_sim_streams_the_true_pose(tmp_path, cfg):
    """``cpsnav sim --realtime --mcap``: the true pose (world → base_link_true), its path and the
    true v, ω are there, as in lockstep; the true pose is near the odometry (which starts at the
    world start pose)."""
    from mcap.reader import make_reader

    path = tmp_path / "rt.mcap"
    assert main(["sim", "--realtime", "--config", str(cfg), "--seconds", "1.5", "--json", "--mcap", str(path)]) == 0
    with open(path, "rb") as f:
        rd = make_reader(f)
        tf, dec, ctl = [], {}, []
        for schema, channel, msg in rd.iter_messages(topics=["/tf", "/cpsnav/control", "/cpsnav/path_true"]):
            d = dec.setdefault(channel.topic, _decoder(schema.name, schema.encoding, schema.data))(msg.data)
            if channel.topic == "/tf":
                tf.append(d)
            elif channel.topic == "/cpsnav/control":
                ctl.append(d)
            else:
                dec["path_true_n"] = dec.get("path_true_n", 0) + 1
    true = [m for m in tf if m["child_frame_id"] == "base_link_true"]
    odo = [m for m in tf if m["child_frame_id"] == "base_link"]
    assert len(true) >= 0.8 * len(ctl) and odo and dec.get("path_true_n", 0) >= 1
    # odometry starts at the world start pose and the robot drove (or waited) for 1.5 s: they agree roughly
    for a, b in zip(true[-1:] + true[:1], odo[-1:] + odo[:1]):
        assert abs(a["translation"].get("x", 0.0) - b["translation"].get("x", 0.0)) < 0.1
        assert abs(a["translation"].get("y", 0.0) - b["translation"].get("y", 0.0)) < 0.1
    assert sum(c["v_true"] is not None for c in ctl) >= 0.8 * len(ctl)


def test_the_sdk_refuses_a_client_offering_only_foxglove_websocket_v1():
    """What foxglove-sdk 0.30 really does (docs/live.md): its server speaks only
    ``foxglove.sdk.v1``; a client offering only the issue's ``foxglove.websocket.v1`` gets HTTP
    400; one offering both gets ``foxglove.sdk.v1``. If an SDK version accepts the old name,
    this test fails and the docs and the clients above can say so."""
    sink = FoxgloveSink(live=("127.0.0.1", 0))
    url = f"ws://127.0.0.1:{sink.port}"

    async def offer(sub):
        try:
            async with websockets.connect(url, subprotocols=sub, open_timeout=20) as ws:
                return ws.subprotocol
        except websockets.InvalidStatus as exc:
            return exc.response.status_code

    try:
        assert asyncio.run(offer(["foxglove.websocket.v1"])) == 400
        assert asyncio.run(offer(["foxglove.websocket.v1", "foxglove.sdk.v1"])) == "foxglove.sdk.v1"
    finally:
        sink.close()


def test_the_end_event_reaches_a_viewer_that_is_behind_while_another_stalls():
    """The SDK's stop() closes a viewer that is behind with its queued messages unsent; the
    publisher keeps the server up (at most END_LINGER_S) until every viewer has gone, so a slow
    reader still gets every message up to the run's end event, with a stalled viewer attached."""
    import threading

    from cpsnav import live

    pub = live._Publisher(("127.0.0.1", 0), None, False)
    n_msgs = 200
    closed = threading.Event()

    def produce():
        for i in range(n_msgs):
            pub._log("Info", f"m{i} " + "x" * 50_000, float(i))
        pub.handle("end", live._End(float(n_msgs), "run ended: test"))
        pub.close_writer()
        pub.close()
        closed.set()

    async def clients():
        url = f"ws://127.0.0.1:{pub.port}"
        sub = ["foxglove.sdk.v1"]
        stalled = await websockets.connect(url, subprotocols=sub, max_size=None, max_queue=1)
        got = []
        try:
            async with websockets.connect(url, subprotocols=sub, max_size=None) as ws:
                while True:
                    raw = await asyncio.wait_for(ws.recv(), timeout=30)
                    if isinstance(raw, str):
                        m = json.loads(raw)
                        if m.get("op") == "advertise":
                            s = json.dumps({"op": "subscribe",
                                            "subscriptions": [{"id": c["id"], "channelId": c["id"]}
                                                              for c in m["channels"]]})
                            await ws.send(s)
                            await stalled.send(s)
                            await asyncio.to_thread(wait_until, lambda: len(pub.viewers) == 2, 10)
                            threading.Thread(target=produce, daemon=True).start()
                        continue
                    got.append(raw)
                    if b"run ended" in raw:
                        break
                    await asyncio.sleep(0.005)   # a viewer slower than the publisher
        except websockets.ConnectionClosed:
            pass
        finally:
            stalled.transport.abort()
        return got

    got = asyncio.run(clients())
    assert wait_until(closed.is_set, 20)
    assert len(got) == n_msgs + 1 and b"run ended" in got[-1], len(got)
