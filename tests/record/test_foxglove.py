"""``--foxglove`` episodes carry valid foxglove.Grid and foxglove.SceneUpdate messages."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader

from record.config import load_study
from record.run import RunOptions, record_study
from tests.conftest import REPO, STUDIES

SHARED = REPO.parent / "shared" / "data" / "foxglove-jsonschema"  # Foxglove's schemas, as distributed
FOXGLOVE = REPO / "data" / "foxglove"  # the copy Groundhog ships and embeds


@pytest.fixture(scope="module")
def episodes(tmp_path_factory):
    out = tmp_path_factory.mktemp("foxglove")
    swarm = load_study(STUDIES / "swarm-map-d.toml")
    record_study(swarm, out=out, trials=1, arms=["ate-d"], foxglove=True, run=RunOptions(workers=1, progress=False))
    single = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    record_study(single, out=out, trials=1, arms=["fsm-T0"], foxglove=True, run=RunOptions(workers=1, progress=False))
    return sorted(Path(out).rglob("*.mcap"))


def test_the_shipped_schemas_are_foxgloves_own():
    for name in ("foxglove.Grid", "foxglove.SceneUpdate"):
        assert json.loads((FOXGLOVE / f"{name}.json").read_text())["title"] == name
        if SHARED.exists():
            assert (FOXGLOVE / f"{name}.json").read_bytes() == (SHARED / f"{name}.json").read_bytes()


def test_messages_validate_against_foxglove_schemas(episodes):
    validators = {
        name: jsonschema.Draft202012Validator(json.loads((FOXGLOVE / f"{name}.json").read_text()))
        for name in ("foxglove.Grid", "foxglove.SceneUpdate")
    }
    assert len(episodes) == 2
    for path in episodes:
        seen = set()
        with open(path, "rb") as f:
            messages = make_reader(f).iter_messages(
                topics=["/foxglove/grid", "/foxglove/scene"], ending_before=40 * 10**9
            )
            for schema, channel, message in messages:
                assert schema.data == (FOXGLOVE / f"{schema.name}.json").read_bytes()  # embedded unchanged
                validators[schema.name].validate(json.loads(message.data))
                seen.add(channel.topic)
        assert seen == {"/foxglove/grid", "/foxglove/scene"}


def test_grid_encodes_home_and_food(episodes):
    path = next(p for p in episodes if "swarm-map-d" in str(p))
    with open(path, "rb") as f:
        first = next(m for _, _, m in make_reader(f).iter_messages(topics=["/foxglove/grid"]))
    grid = json.loads(first.data)
    data = base64.b64decode(grid["data"])
    width = grid["column_count"]
    assert len(data) == 2 * 25 * 25 and grid["row_stride"] == 2 * width
    cell = lambda x, y: (data[2 * (y * width + x)], data[2 * (y * width + x) + 1])  # noqa: E731
    assert cell(12, 12) == (1, 0)  # home
    assert cell(4, 20) == (3, 1) and cell(20, 4) == (3, 7)  # NW food heading E, SE food heading S
    assert cell(12, 20) == (0, 0)
