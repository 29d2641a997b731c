"""Recorded episodes are byte-identical to the golden ones (see README.md in this folder)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest

from record import load_study, resolve_study
from replay import record_study

HERE = Path(__file__).resolve().parent
ENTRIES = json.loads((HERE / "hashes.json").read_text(encoding="utf-8"))
ALL = os.environ.get("GROUNDHOG_GOLDEN") == "all"


def _study(name: str):
    return load_study(HERE / name if name.endswith(".toml") else resolve_study(name))


def _cases():
    for e in ENTRIES:
        if not ALL and (e["trials"] < 3 and not e["foxglove"]):
            continue  # the default run checks trial 0 of the main seed of every set (and Foxglove)
        label = f"{Path(e['study']).stem}-seed{e['seed']}{'-fox' if e['foxglove'] else ''}"
        yield pytest.param(e, id=label)


@pytest.mark.parametrize("entry", list(_cases()))
def test_episodes_match_the_golden_hashes(entry, tmp_path: Path) -> None:
    study = _study(entry["study"])
    trials = entry["trials"] if ALL else 1
    record_study(study, out=tmp_path, trials=trials, seed=entry["seed"], workers=2, progress=False,
                 foxglove=entry["foxglove"])  # fmt: skip
    root = tmp_path / study.name
    got = {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in root.rglob("*.mcap")}
    assert got, "nothing was recorded"
    expected = {k: v for k, v in entry["files"].items() if ALL or k in got}
    assert set(got) == set(expected), sorted(set(got) ^ set(expected))[:5]
    differ = sorted(k for k in expected if got[k] != expected[k])
    assert not differ, f"{len(differ)} of {len(expected)} episodes differ from the golden ones, first: {differ[:3]}"
