"""``replay serve``: a Foxglove WebSocket client on localhost sees the channels, every message in order, and seeks."""

from __future__ import annotations

import json
import struct
import threading
import time
from pathlib import Path

import pytest

from record import load_study, resolve_study
from record.episode import NS_PER_STEP, read_episode
from record.run import RunOptions, record_study
from replay.serve import PROGRESS_TOPIC, build_timeline, layout_path, serve

pytest.importorskip("foxglove", reason="the Foxglove SDK is the extra 'foxglove'; the test extra installs it")
sync_client = pytest.importorskip("websockets.sync.client", reason="websockets is in the test extra")

DERIVED = ("/foxglove/grid", "/foxglove/scene")


def _record(out: Path, *, foxglove: bool) -> Path:
    study = load_study(resolve_study("swarm-both-ambiguities"))
    record_study(study, out=out, trials=1, arms=["ate-b"], foxglove=foxglove, run=RunOptions(progress=False, workers=1))
    return next((out / study.name / "episodes" / "ate-b").glob("*.mcap"))


class _Client:
    """Just enough of the Foxglove WebSocket protocol to subscribe, play and seek (either subprotocol name)."""

    def __init__(self, port: int, subprotocol: str = "foxglove.sdk.v1") -> None:
        self._connection = sync_client.connect(f"ws://127.0.0.1:{port}", subprotocols=[subprotocol], max_size=None)
        self.info: dict = {}
        self.channels: dict[int, dict] = {}
        self.topic_of: dict[int, str] = {}

    def __enter__(self) -> _Client:
        self.ws = self._connection.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._connection.__exit__(*exc)

    def handshake(self, topics: set[str]) -> None:
        deadline = time.monotonic() + 20
        while not topics <= {c["topic"] for c in self.channels.values()}:
            assert time.monotonic() < deadline, f"advertised: {[c['topic'] for c in self.channels.values()]}"
            frame = self.ws.recv(timeout=20)
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    self.info = msg
                elif msg["op"] == "advertise":
                    self.channels.update({c["id"]: c for c in msg["channels"]})
        subs = [{"id": i, "channelId": cid} for i, cid in enumerate(self.channels)]
        self.topic_of = {s["id"]: self.channels[s["channelId"]]["topic"] for s in subs}
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def control(self, play: bool, speed: float, seek: int | None = None) -> None:
        rid = b"groundhog-test"
        self.ws.send(
            bytes([3]) + struct.pack("<BfBQI", 0 if play else 1, speed, seek is not None, seek or 0, len(rid)) + rid
        )

    def messages(self, count: int, timeout: float = 60) -> list[tuple[str, int, bytes]]:
        out: list[tuple[str, int, bytes]] = []
        deadline = time.monotonic() + timeout
        while len(out) < count:
            assert time.monotonic() < deadline, f"received {len(out)} of {count} messages"
            frame = self.ws.recv(timeout=timeout)
            if isinstance(frame, bytes) and frame[0] == 1:  # message data
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                out.append((self.topic_of[sub], log_time, frame[13:]))
        return out


@pytest.fixture
def server(tmp_path: Path):
    path = _record(tmp_path / "plain", foxglove=False)
    started = threading.Event()
    stop = threading.Event()
    port: list[int] = []

    def ready(srv) -> None:
        port.append(srv.port)
        started.set()

    thread = threading.Thread(
        target=serve, args=([path],), kwargs={"port": 0, "ready": ready, "stop": stop}, daemon=True
    )
    thread.start()
    assert started.wait(30), "the server did not start"
    yield path, port[0]
    stop.set()
    thread.join(10)


@pytest.mark.parametrize("subprotocol", ["foxglove.sdk.v1", "foxglove.websocket.v1"])
def test_a_client_gets_the_channels_every_message_in_order_and_can_seek(server, tmp_path: Path, subprotocol) -> None:
    """Both generations of clients (the SDK's name and @foxglove/ws-protocol's) through one port."""
    path, port = server
    ep = read_episode(path)
    recorded = sorted(((m.topic, m.log_time, m.data) for m in ep.raw), key=lambda m: m[1])
    with _Client(port, subprotocol) as client:
        assert client.ws.subprotocol == subprotocol
        _play_and_seek(client, ep, recorded, tmp_path)


def test_a_client_that_joins_after_the_end_gets_the_final_state(server) -> None:
    path, port = server
    ep = read_episode(path)
    steps = ep.info.steps
    with _Client(port) as first:
        first.handshake(set(ep.topics) | set(DERIVED) | {PROGRESS_TOPIC})
        first.control(play=True, speed=1000.0)
        first.messages(len(ep.raw) + 3 * steps)  # played to the end
    with _Client(port, "foxglove.websocket.v1") as late:
        late.handshake(set(DERIVED) | {PROGRESS_TOPIC})
        got = late.messages(3, timeout=20)
    assert {topic for topic, _t, _d in got} == {*DERIVED, PROGRESS_TOPIC}
    last = (steps - 1) * NS_PER_STEP
    assert {t for _topic, t, _d in got} == {last}
    progress = next(json.loads(d) for topic, _t, d in got if topic == PROGRESS_TOPIC)
    assert progress["U"] == [a.U for a in ep.summary.agents]


_NODE_CLIENT = r"""
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const [url, expected] = [process.argv[2], Number(process.argv[3])];
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const topics = new Map();
const got = [];
let playing = false;
client.on("advertise", (channels) => {
  for (const c of channels) topics.set(client.subscribe(c.id), c.topic);
  if (!playing && [...topics.values()].includes("/step")) {
    playing = true;
    const rid = Buffer.from("node");
    const frame = Buffer.alloc(1 + 1 + 4 + 1 + 8 + 4 + rid.length);
    frame.writeUInt8(3, 0); frame.writeUInt8(0, 1); frame.writeFloatLE(500, 2); frame.writeUInt8(0, 6);
    frame.writeBigUInt64LE(0n, 7); frame.writeUInt32LE(rid.length, 15); rid.copy(frame, 19);
    setTimeout(() => ws.send(frame), 200);
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const bytes = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
  got.push([topics.get(subscriptionId), timestamp.toString(), bytes.toString("base64")]);
  if (got.length === expected) process.stdout.write(JSON.stringify(got), () => process.exit(0));
});
client.on("error", (e) => { console.error(String(e)); process.exit(2); });
setTimeout(() => { console.error(`received ${got.length} of ${expected}`); process.exit(3); }, 60000);
"""


def _node_modules(cache: Path) -> Path:
    """@foxglove/ws-protocol 0.8 and ws, installed once from the npm registry (the test extra's npm step)."""
    import shutil
    import subprocess

    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node and npm are not installed: the @foxglove/ws-protocol client test needs them")
    folder = cache / "foxglove-ws-protocol-0.8"
    if not (folder / "node_modules" / "@foxglove" / "ws-protocol").is_dir():
        folder.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            ["npm", "install", "--no-audit", "--no-fund", "--prefix", str(folder), "@foxglove/ws-protocol@0.8", "ws@8"],
            check=True,
            capture_output=True,
            timeout=300,
        )
    return folder


def test_the_npm_foxglove_client_gets_every_message_in_order(server, tmp_path: Path, pytestconfig) -> None:
    """Acceptance: @foxglove/ws-protocol's FoxgloveClient (subprotocol foxglove.websocket.v1)."""
    import base64
    import subprocess

    cache = getattr(pytestconfig, "cache", None)  # absent under -p no:cacheprovider
    folder = _node_modules(Path(cache.mkdir("node")) if cache is not None else tmp_path / "node")
    path, port = server
    ep = read_episode(path)
    recorded = sorted(((m.topic, m.log_time, m.data) for m in ep.raw), key=lambda m: m[1])
    script = folder / "client.js"
    script.write_text(_NODE_CLIENT)
    expected = len(recorded) + 3 * ep.info.steps
    run = subprocess.run(
        ["node", str(script), f"ws://127.0.0.1:{port}", str(expected)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=folder,
    )
    assert run.returncode == 0, run.stderr
    got = [(topic, int(t), base64.b64decode(d)) for topic, t, d in json.loads(run.stdout)]
    assert [m for m in got if m[0] in ep.topics] == recorded
    assert [t for _topic, t, _d in got] == sorted(t for _topic, t, _d in got)


def _play_and_seek(client: _Client, ep, recorded: list, tmp_path: Path) -> None:
    steps = ep.info.steps
    client.handshake(set(ep.topics) | set(DERIVED) | {PROGRESS_TOPIC})
    assert client.info["name"] == "groundhog replay"
    assert {"time", "playbackControl"} <= set(client.info["capabilities"])
    schemas = {c["topic"]: c["schemaName"] for c in client.channels.values()}
    assert schemas["/step"] == ep.topics["/step"] and schemas["/foxglove/grid"] == "foxglove.Grid"
    assert all(c["encoding"] == "json" for c in client.channels.values())

    client.control(play=True, speed=200.0)
    got = client.messages(len(recorded) + 3 * steps)
    # the recorded topics: every message, in the file's time order, byte for byte
    assert [m for m in got if m[0] in ep.topics] == recorded
    times = [t for _topic, t, _data in got]
    assert times == sorted(times)
    # derived topics: one grid, one scene and one progress message per step, equal to what --foxglove records
    with_viz = read_episode(_record(tmp_path / "viz", foxglove=True))
    for topic in DERIVED:
        assert [(t, d) for tp, t, d in got if tp == topic] == [
            (m.log_time, m.data) for m in with_viz.raw if m.topic == topic
        ]
    progress = [json.loads(d) for tp, _t, d in got if tp == PROGRESS_TOPIC]
    assert len(progress) == steps
    assert progress[-1]["U"] == [a.U for a in ep.summary.agents]

    seek = 100 * NS_PER_STEP
    client.control(play=False, speed=200.0, seek=seek)  # paused at step 100: its messages come at once
    at = [m for m in recorded if m[1] == seek]
    first = client.messages(len(at) + 3)
    assert [m for m in first if m[0] in ep.topics] == at and {m[1] for m in first} == {seek}
    client.control(play=True, speed=200.0)
    rest = client.messages(len([m for m in recorded if m[1] > seek]) + 3 * (steps - 101))
    assert [m for m in rest if m[0] in ep.topics] == [m for m in recorded if m[1] > seek]


def test_client_log_escapes_and_holds_back_a_flood() -> None:
    import io
    import logging

    from replay.serve import ClientLog

    out = io.StringIO()
    handler = ClientLog(out, burst=3, window=60)
    for i in range(50):
        handler.emit(logging.LogRecord("foxglove.x", logging.ERROR, "", 0, "bad \x1b[31m%s\nline", (i,), None))
    handler.flush_held()
    lines = out.getvalue().splitlines()
    assert lines[:3] == [f"foxglove: bad \\x1b[31m{i}\\nline" for i in range(3)]
    assert lines[3:] == ["foxglove: 47 more messages about clients held back in the last 60 s"]


def _layout_topics(layout: dict) -> dict[str, set[str]]:
    """Each panel's topics: a 3D panel's, a plot's path prefixes, a raw-message panel's path."""
    found: dict[str, set[str]] = {}
    for name, panel in layout["configById"].items():
        if "topics" in panel:
            found[name] = set(panel["topics"])
        elif "paths" in panel:
            found[name] = {p["value"].split(".")[0] for p in panel["paths"]}
        else:
            found[name] = {panel["topicPath"].split(".")[0]}
    return found


def _one_episode(tmp_path: Path, world: str) -> Path:
    if world == "foraging-fullmap":
        study, arm = load_study(resolve_study("single-fsm-vs-mdp")), "fsm-T1"
    elif world == "foraging-swarm":
        study, arm = load_study(resolve_study("swarm-both-ambiguities")), "baseline-b"
    elif world == "traffic":
        study, arm = load_study(resolve_study("traffic-mm-pomdp")), "fsm-T0O0"
    else:
        text = (
            'reproduces = "Table 4.5.2"\ntitle = "t"\nseed = 1\ntrials = 1\n[defaults]\nworld = "gymnasium"\n'
            'env_id = "CartPole-v1"\nsteps = 50\n[columns.plain]\nlabel = "p"\n[groups.random]\nlabel = "r"\n'
            'policy = { kind = "random" }\n[groups.also]\nlabel = "a"\npolicy = { kind = "random" }\n'
            '[[comparisons]]\nname = "c"\nbaseline = "random"\nmethods = ["also"]\n'
        )
        (tmp_path / "gym-study.toml").write_text(text)
        study, arm = load_study(tmp_path / "gym-study.toml"), "random-plain"
    record_study(study, out=tmp_path, trials=1, arms=[arm], run=RunOptions(progress=False, workers=1))
    return next((tmp_path / study.name / "episodes" / arm).glob("*.mcap"))


@pytest.mark.parametrize("world", ["foraging-fullmap", "foraging-swarm", "traffic", "gymnasium"])
def test_each_panel_of_the_worlds_layout_names_a_topic_and_frame_the_server_publishes(tmp_path: Path, world) -> None:
    """Acceptance: the shipped layout of each world shows only what is served for it, in its frame."""
    path = _one_episode(tmp_path, world)
    timeline = build_timeline([path])
    assert timeline.layouts == [layout_path(world)]
    layout = json.loads(layout_path(world).read_text(encoding="utf-8"))
    for panel, topics in _layout_topics(layout).items():
        assert topics and topics <= set(timeline.channels), (world, panel, topics)
    messages = timeline.messages(0)
    progress = [json.loads(d) for _t, topic, d in messages if topic == PROGRESS_TOPIC]
    assert len(progress) == read_episode(path).info.steps  # every world's progress is served
    three_d = [p for name, p in layout["configById"].items() if name.startswith("3D!")]
    frames = {json.loads(d)["frame_id"] for _t, topic, d in messages if topic == "/foxglove/grid"}
    frames |= {
        e["frame_id"] for _t, topic, d in messages if topic == "/foxglove/scene" for e in json.loads(d)["entities"]
    }
    for panel in three_d:
        assert frames == {panel["followTf"]}, (world, frames)

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


@pytest.mark.slow
def test_the_cli_serves_on_localhost_and_stops_on_ctrl_c(tmp_path: Path) -> None:
    import re
    import signal
    import subprocess
    import sys

    path = _record(tmp_path, foxglove=False)
    errors = tmp_path / "stderr.txt"
    with open(errors, "w") as stderr:
        proc = subprocess.Popen(
            [sys.executable, "-m", "groundhog", "replay", "serve", str(path.parent), "--port", "0"],
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
        )
    try:
        line = proc.stdout.readline()
        found = re.match(r"serving 1 episode on ws://127\.0\.0\.1:(\d+)", line)
        assert found, line + errors.read_text()
        with _Client(int(found.group(1))) as client:
            client.handshake({"/step"})
            assert client.info["name"] == "groundhog replay"
            for i in range(100):  # a hostile client: escapes in every bad message, a flood of them
                client.ws.send(json.dumps({"op": f"subscribe\x1b[2J\x1b]0;owned\x07{i}"}))
            time.sleep(1)
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 0, errors.read_text()
    complaints = errors.read_text().splitlines()
    assert "\x1b" not in errors.read_text() and "\\x1b[2J" in complaints[0]
    assert 1 < len(complaints) <= 12 and "held back" in complaints[-1], complaints
    bad = subprocess.run(
        [sys.executable, "-m", "groundhog", "replay", "serve", str(tmp_path / "nothing")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode != 0 and "no such episode or folder" in bad.stderr and "Traceback" not in bad.stderr
