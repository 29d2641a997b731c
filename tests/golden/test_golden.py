"""Recorded episodes are byte-identical to the golden ones (see README.md in this folder)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest

from record import load_study, resolve_study
from record.run import RunOptions, record_study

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
        # every seed of the scenario-options set takes 7-9 s: in the slow part of the run
        options = Path(e["study"]).stem == "swarm-options"
        yield pytest.param(e, id=label, marks=[pytest.mark.slow] if options else [])


@pytest.mark.parametrize("entry", list(_cases()))
def test_episodes_match_the_golden_hashes(entry, tmp_path: Path) -> None:
    study = _study(entry["study"])
    trials = entry["trials"] if ALL else 1
    record_study(
        study,
        out=tmp_path,
        trials=trials,
        seed=entry["seed"],
        foxglove=entry["foxglove"],
        run=RunOptions(workers=2, progress=False),
    )
    root = tmp_path / study.name
    got = {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in root.rglob("*.mcap")}
    assert got, "nothing was recorded"
    expected = {k: v for k, v in entry["files"].items() if ALL or k in got}
    assert set(got) == set(expected), sorted(set(got) ^ set(expected))[:5]
    differ = sorted(k for k in expected if got[k] != expected[k])
    assert not differ, f"{len(differ)} of {len(expected)} episodes differ from the golden ones, first: {differ[:3]}"


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in root.rglob("*.mcap")}


def _golden(study: str, seed: int) -> dict[str, str]:
    return next(e["files"] for e in ENTRIES if e["study"] == study and e["seed"] == seed and not e["foxglove"])


def test_a_compiled_loop_that_runs_short_runs_again_with_more_room(tmp_path: Path, monkeypatch) -> None:
    """Too few draws, too small logs and message buffer: the loop grows them and gives the same episode."""
    from policies.swarm import NoteLog
    from record.episode.compiled.swarm_json import Messages
    from record.run.loops import SwarmKit
    from record.worlds.swarm import EventLog

    init = SwarmKit.__init__

    def tiny(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.words_per_stream = 1
        self.notes, self.events = NoteLog.empty(1), EventLog.empty(1)
        self.messages = Messages.empty(70000, 2)

    monkeypatch.setattr(SwarmKit, "__init__", tiny)
    study = _study("swarm-both-ambiguities")
    record_study(study, out=tmp_path, trials=1, arms=["ate-b", "baseline-c"], run=RunOptions(workers=1, progress=False))
    got = _hashes(tmp_path / study.name)
    assert len(got) == 2 and all(h == _golden("swarm-both-ambiguities", study.seed)[k] for k, h in got.items())


@pytest.mark.slow
def test_without_the_compiler_the_episodes_are_the_same(tmp_path: Path) -> None:
    """``NUMBA_DISABLE_JIT=1`` runs the same rules as plain Python: the same bytes (a sample)."""
    import subprocess
    import sys

    script = (
        "import pathlib, sys\n"
        "from record import load_study, resolve_study\n"
        "from record.run import RunOptions, record_study\n"
        "for name, arms in (('swarm-both-ambiguities', ['ate-b']), ('gd-recursive', ['recursive-a'])):\n"
        "    s = load_study(resolve_study(name))\n"
        "    one = RunOptions(workers=1, progress=False)\n"
        "    record_study(s, out=pathlib.Path(sys.argv[1]), trials=1, arms=arms, run=one)\n"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    subprocess.run([sys.executable, "-c", script, str(tmp_path)], check=True, env=env, timeout=600)
    for name in ("swarm-both-ambiguities", "gd-recursive"):
        got = _hashes(tmp_path / name)
        golden = _golden(name, _study(name).seed)
        assert got and all(golden[k] == h for k, h in got.items()), name
