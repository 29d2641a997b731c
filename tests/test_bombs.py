"""Small inputs cannot make a command do unbounded work (issue 26, hole 5): each of these files is
refused in one line, in under 10 s of CPU and under 1 GB resident."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import pytest
import zstandard
from mcap.opcode import Opcode

from record.episode.container.mcap_scan import MAGIC
from tests.conftest import STUDIES
from tests.support.measure import measured

pytestmark = pytest.mark.slow  # each case is measured in a child process: a minute in all

SECONDS, MEGABYTES = 10, 1024


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _string(text: str | bytes) -> bytes:
    data = text.encode() if isinstance(text, str) else text
    return struct.pack("<I", len(data)) + data


def _chunk(records: bytes, *, declared: int | None = None, payload: bytes | None = None) -> bytes:
    """A zstd chunk of ``records`` (or of ``payload`` as given), declaring ``declared`` bytes."""
    data = zstandard.ZstdCompressor().compress(records) if payload is None else payload
    size = len(records) if declared is None else declared
    body = struct.pack("<QQQI", 0, 0, size, zlib.crc32(records)) + _string("zstd") + struct.pack("<Q", len(data)) + data
    return _record(Opcode.CHUNK, body)


def _header() -> bytes:
    return _record(Opcode.HEADER, _string("") + _string("bomb"))


def _episode() -> bytes:
    """A well-formed ``episode`` metadata record, so that a reader gets past it to the bomb."""
    from record.episode import encode_metadata
    from tests.support.episodes import info

    entries = b"".join(_string(k) + _string(v) for k, v in encode_metadata(info()).items())
    return _record(Opcode.METADATA, _string("episode") + struct.pack("<I", len(entries)) + entries)


def _file(*records: bytes) -> bytes:
    """A complete MCAP file: header, an episode record, ``records``, DataEnd, a footer."""
    end = _record(Opcode.DATA_END, struct.pack("<I", 0)) + _record(Opcode.FOOTER, struct.pack("<QQI", 0, 0, 0))
    return MAGIC + _header() + _episode() + b"".join(records) + end + MAGIC


def _zeros_frame(size: int) -> bytes:
    """A zstd frame of ``size`` zero bytes, made in pieces (it declares its size)."""
    compressor = zstandard.ZstdCompressor().compressobj(size=size)
    piece = bytes(16 << 20)
    out = []
    left = size
    while left:
        n = min(left, len(piece))
        out.append(compressor.compress(piece[:n]))
        left -= n
    out.append(compressor.flush())
    return b"".join(out)


def _channels_bomb(path: Path) -> None:
    """300,000 messages, then 65,000 channel declarations (a quadratic check took 400 s)."""
    from record.episode import SCHEMAS, json_schema

    name = "groundhog.foraging.Step/1"
    real = json_schema(SCHEMAS[name], title=name)
    schema = _record(Opcode.SCHEMA, struct.pack("<H", 1) + _string(name) + _string("jsonschema") + _string(real))

    def channel(c: int) -> bytes:
        body = struct.pack("<HH", c, 1) + _string("/step") + _string("json")
        return _record(Opcode.CHANNEL, body + struct.pack("<I", 0))

    message = _record(Opcode.MESSAGE, struct.pack("<HIQQ", 1, 0, 0, 0) + b"{}")
    records = schema + channel(1) + message * 300_000 + b"".join(channel(c) for c in range(2, 65_002))
    path.write_bytes(_file(_chunk(records)))


def _bombs(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    """name → (groundhog arguments, a phrase of the one-line refusal)."""
    out: dict[str, tuple[list[str], str]] = {}
    zeros = tmp_path / "zeros.mcap"
    with open(zeros, "wb") as f:
        f.write(MAGIC)
        f.write(bytes(100 << 20))
    out["magic-then-zeros"] = (["datasets", "validate", str(zeros)], "opcode 0x00")
    big = tmp_path / "zstd-4gb.mcap"
    big.write_bytes(_file(_chunk(b"", declared=4 << 30, payload=_zeros_frame(1 << 20))))
    out["chunk-declares-4gb"] = (["datasets", "validate", str(big)], "beyond the reader's limit")
    lie = tmp_path / "zstd-frame-lies.mcap"
    lie.write_bytes(_file(_chunk(b"\x00" * 16, declared=16, payload=_zeros_frame(200 << 20))))
    out["frame-larger-than-chunk"] = (["datasets", "validate", str(lie)], "holds a zstd frame of 209,715,200 bytes")
    many = tmp_path / "zstd-many.mcap"
    frame = _zeros_frame(200 << 20)
    many.write_bytes(_file(*[_chunk(b"\x00" * (200 << 20), payload=frame) for _ in range(20)]))
    out["twenty-200mb-chunks"] = (["datasets", "validate", str(many)], "a decompression bomb")
    channels = tmp_path / "channels.mcap"
    _channels_bomb(channels)
    out["65000-channels"] = (["datasets", "validate", str(channels)], "more than 256 channels")
    schema = tmp_path / "schema.mcap"
    body = (
        struct.pack("<H", 1) + _string("groundhog.foraging.Step/1") + _string("jsonschema") + _string(b" " * (10 << 20))
    )
    schema.write_bytes(_file(_chunk(_record(Opcode.SCHEMA, body))))
    out["10mb-schema"] = (["datasets", "validate", str(schema)], "beyond any schema of this format")
    string = tmp_path / "string.mcap"
    topic = _string(b"/" + b"x" * (200 << 20))
    string.write_bytes(_file(_chunk(_record(Opcode.CHANNEL, struct.pack("<HH", 1, 1) + topic + _string("json")))))
    out["200mb-string"] = (["datasets", "validate", str(string)], "a decompression bomb")
    root = tmp_path / "root"
    root.mkdir()
    out["sql-repeat"] = (["datasets", "ls", str(root), "--where", "length(repeat('a', 2000000000)) > 0"], "repeat")
    out["sql-setting"] = (
        ["datasets", "ls", str(root), "--where", "current_setting('home_directory') IS NOT NULL"],
        "current_setting",
    )
    pomdp = tmp_path / "dense.pomdp"
    pomdp.write_text("discount: 0.95\nvalues: reward\nstates: 15000\nactions: 1\nobservations: 2\nT: * uniform\n")
    out["pomdp-15000-states"] = (
        ["pomdp", "solve", str(pomdp), "--out", str(tmp_path / "x.alpha"), "--time-limit", "20"],
        "beyond the reader's limit",
    )
    nan = tmp_path / "nan.toml"
    nan.write_text(
        (STUDIES / "single-fsm-vs-mdp.toml").read_text().replace('kind = "mdp",', 'kind = "mdp", epsilon = nan,')
    )
    out["epsilon-nan"] = (
        ["record", str(nan), "--trials", "1", "--out", str(tmp_path / "o")],
        "epsilon must be a finite number",
    )
    bag = tmp_path / "bag.mcap"
    bag.write_bytes(_file(_chunk(b"", declared=2 << 30, payload=_zeros_frame(1 << 20))))
    out["ros2-bag-chunk-2gb"] = (["datasets", "import-ros2", str(bag), "--out", str(tmp_path / "r")], "not imported")
    return out


_NAMES = [
    "magic-then-zeros",
    "chunk-declares-4gb",
    "frame-larger-than-chunk",
    "twenty-200mb-chunks",
    "65000-channels",
    "10mb-schema",
    "200mb-string",
    "sql-repeat",
    "sql-setting",
    "pomdp-15000-states",
    "epsilon-nan",
    "ros2-bag-chunk-2gb",
]


@pytest.fixture(scope="module")
def bombs(tmp_path_factory) -> dict[str, tuple[list[str], str]]:
    return _bombs(tmp_path_factory.mktemp("bombs"))


@pytest.mark.parametrize("name", _NAMES)
def test_a_small_input_is_refused_in_one_line_quickly_and_in_little_memory(bombs, name):
    args, phrase = bombs[name]
    code, text, cpu, peak = measured(args)
    lines = [line for line in text.splitlines() if line.strip()]
    assert code != 0 and "Traceback" not in text, text
    assert phrase in text, text
    assert cpu < SECONDS and peak < MEGABYTES, (name, cpu, peak)
    refusals = [line for line in lines if "groundhog: error" in line or ": " in line]
    assert 1 <= len(refusals) <= 2, lines  # one line (validate adds its count line)
