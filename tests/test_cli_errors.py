"""Every way a user (or a file) can get a command wrong ends in one line: the exit code of
docs/cli.md, a message naming the cause, no traceback, nothing left behind."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from groundhog.cli import main
from tests.conftest import REPO, STUDIES


def _study(tmp: Path, name: str, source: str, *replacements: tuple[str, str]) -> str:
    text = (STUDIES / f"{source}.toml").read_text()
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return str(path)


def _map(tmp: Path, name: str, rows: list[str]) -> str:
    path = tmp / f"{name}.txt"
    path.write_text("\n".join(rows) + "\n")
    return str(path)


def _cases(tmp: Path) -> dict[str, tuple[list[str], int, str]]:
    """name → (argv, exit code, a phrase the one-line message must hold)."""
    a_file = tmp / "a-file"
    a_file.write_text("not a folder")
    garbage = tmp / "garbage.npz"
    garbage.write_bytes(b"PK\x03\x04 and then nothing a zip holds")
    np.savez(tmp / "whole.npz", a=np.zeros(1000))
    cut = tmp / "cut.npz"
    cut.write_bytes((tmp / "whole.npz").read_bytes()[:300])
    empty = tmp / "empty"
    empty.mkdir()
    crowded = _map(tmp, "crowded", ["1111111", "1111111", "1111111", "111....", "a.H....", ".......", "......."])
    fifo = tmp / "fifo.txt"
    os.mkfifo(fifo)
    fifo_study = tmp / "a-fifo.toml"
    os.mkfifo(fifo_study)
    nested = tmp / "nested.toml"
    nested.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    huge = tmp / "huge.txt"
    with open(huge, "w") as f:
        f.write(("." * 3000 + "\n") * 1500)
    record = ["record", "--trials", "2", "--workers", "1", "--no-progress"]
    recorded = tmp / "recorded"
    assert main([*record, "single-fsm-vs-mdp", "--arms", "fsm-T0", "--out", str(recorded)]) == 0
    episode = str(next(recorded.rglob("*.mcap")))
    pomdp = {}
    for name, line in {
        "states 0": "states: 0",
        "states -3": "states: -3",
        "states 10**11": "states: 99999999999",
        "actions 0": "actions: 0",
        "observations 0": "observations: 0",
    }.items():
        fields = {"states": "states: 2", "actions": "actions: 2", "observations": "observations: 2"}
        fields[line.split(":")[0]] = line
        pomdp[name] = tmp / f"{name.replace(' ', '-')}.pomdp"
        pomdp[name].write_text("discount: 0.95\nvalues: reward\n" + "\n".join(fields.values()) + "\n")
    pomdp["not UTF-8"] = tmp / "latin-1.pomdp"
    pomdp["not UTF-8"].write_bytes(b"discount: 0.95\nvalues: reward\nstates: caf\xe9 b\nactions: 2\nobservations: 2\n")
    alpha = tmp / "short.alpha"
    alpha.write_text("0\n1 2 3\n")
    (tmp / "nan.alpha").write_text("0\nnan 1\n")
    (tmp / "action.alpha").write_text("7\n1 1\n")
    tiger = REPO / "data" / "pomdp" / "tiger.95.pomdp"
    solve = ["pomdp", "solve", "--out", str(tmp / "p.alpha")]
    return {
        "pomdp states: 0": ([*solve, str(pomdp["states 0"])], 2, "line 4: states: 0, but a model needs at least one"),
        "pomdp states: -3": ([*solve, str(pomdp["states -3"])], 2, "line 4: states: -3, but a model needs"),
        "pomdp states: 10**11": ([*solve, str(pomdp["states 10**11"])], 2, "is beyond the reader's limit"),
        "pomdp actions: 0": ([*solve, str(pomdp["actions 0"])], 2, "line 5: actions: 0, but a model needs"),
        "pomdp observations: 0": ([*solve, str(pomdp["observations 0"])], 2, "observations: 0, but a model needs"),
        "pomdp not UTF-8": ([*solve, str(pomdp["not UTF-8"])], 2, "not UTF-8 text"),
        "pomdp policy of another model": (
            ["pomdp", "simulate", str(tiger), str(alpha), "--runs", "2"],
            2,
            "do not make whole vectors",
        ),
        "pomdp policy not finite": (
            ["pomdp", "simulate", str(tiger), str(tmp / "nan.alpha"), "--runs", "2"],
            2,
            "nan.alpha: vector 0: a value that is not finite",
        ),
        "pomdp policy action unknown": (
            ["pomdp", "simulate", str(tiger), str(tmp / "action.alpha"), "--runs", "2"],
            2,
            "vector 0: action 7, but the model's actions are 0–2",
        ),
        "record --out is a file": ([*record, "single-fsm-vs-mdp", "--out", str(a_file)], 3, "is a file, not a folder"),
        "demo --out is a file": (["demo", "--trials", "2", "--out", str(a_file)], 3, "is a file, not a folder"),
        "analyze --out is a file": (["analyze", "single-fsm-vs-mdp", "--out", str(a_file)], 2, "no episodes under"),
        "render --out under a file": (
            ["replay", "render", episode, "--out", str(a_file / "x.gif")],
            3,
            "is a file, not a folder",
        ),
        "analyze with nothing recorded": (
            ["analyze", "single-fsm-vs-mdp", "--out", str(tmp / "none")],
            2,
            "record the study into",
        ),
        "render --fps 0": (["replay", "render", "x.mcap", "--out", "x.gif", "--fps", "0"], 2, "--fps: expected"),
        "render --every 0": (["replay", "render", "x.mcap", "--out", "x.gif", "--every", "0"], 2, "--every"),
        "render --every -1": (["replay", "render", "x.mcap", "--out", "x.gif", "--every", "-1"], 2, "at least 1"),
        "render --scale 0": (["replay", "render", "x.mcap", "--out", "x.gif", "--scale", "0"], 2, "--scale"),
        "ls --limit -1": (["datasets", "ls", str(empty), "--limit", "-1"], 2, "--limit: expected at least 0"),
        "import-npz garbage": (
            ["datasets", "import-npz", str(garbage), "--out", str(tmp / "o")],
            2,
            "not a readable .npz file",
        ),
        "import-npz cut short": (
            ["datasets", "import-npz", str(cut), "--out", str(tmp / "o")],
            2,
            "not a readable .npz file",
        ),
        "--trials 10**12": (
            [*record[:1], "single-fsm-vs-mdp", "--trials", str(10**12), "--out", str(tmp / "o")],
            2,
            "beyond the limit of 10,000,000 trials",
        ),
        "steps 10**12": (
            [
                *record,
                _study(tmp, "steps", "swarm-map-d", ("steps = 300", "steps = 1000000000000")),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "steps = 1000000000000 is beyond the limit",
        ),
        "perception 10**6": (
            [
                *record,
                _study(tmp, "perception", "swarm-map-d", ("perception_range = 2", "perception_range = 1000000")),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "perception_range = 1000000 is beyond",
        ),
        "c_max 10**6": (
            [
                *record,
                _study(tmp, "cmax", "traffic-mm-pomdp", ("c_max = 5", "c_max = 1000000")),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "c_max = 1000000 is beyond the limit of 30",
        ),
        "MCTS iterations 10**12": (
            [
                *record,
                _study(tmp, "mcts", "single-fsm-vs-mdp", ("iterations = 100", "iterations = 1000000000000")),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "iterations = 1000000000000 is beyond",
        ),
        "battery 10**9 for an MDP": (
            [
                *record,
                _study(tmp, "battery", "single-fsm-vs-mdp", ("battery_size = 10", "battery_size = 1000000000")),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "battery_size = 1000000000 is beyond",
        ),
        "7x7 map with 24 food for an MDP": (
            [
                *record,
                _study(tmp, "crowded", "single-fsm-vs-mdp", ('map = "5x5-t0"', f'map = "{crowded}"')),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "MDP would have",
        ),
        "3000x1500 map": (
            [
                *record,
                _study(tmp, "huge", "single-fsm-vs-mdp", ('map = "5x5-t0"', f'map = "{huge}"')),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "larger than 4 MB",
        ),
        "map /dev/zero": (
            [
                *record,
                _study(tmp, "zero", "single-fsm-vs-mdp", ('map = "5x5-t0"', 'map = "/dev/zero"')),
                "--out",
                str(tmp / "o"),
            ],
            2,
            "a path inside the study's folder",
        ),
        "map /etc/passwd": (
            [*record, _study(tmp, "passwd", "single-fsm-vs-mdp", ('map = "5x5-t0"', 'map = "/etc/passwd"'))],
            2,
            "a path inside the study's folder",
        ),
        "map ../outside.txt": (
            [*record, _study(tmp, "up", "single-fsm-vs-mdp", ('map = "5x5-t0"', 'map = "../outside.txt"'))],
            2,
            "a path inside the study's folder",
        ),
        "map a FIFO": (
            [*record, _study(tmp, "fifo-map", "single-fsm-vs-mdp", ('map = "5x5-t0"', f'map = "{fifo}"'))],
            2,
            "not a regular file",
        ),
        "study nested 5000 deep": ([*record, str(nested)], 2, "nested hundreds deep"),
        "study a FIFO": ([*record, str(fifo_study)], 2, "not a regular file"),
        "validate on no episodes": (["datasets", "validate", str(empty)], 1, "no episodes found under"),
        "verify on no episodes": (["replay", "verify", str(empty)], 1, "no episodes found under"),
        "a misspelled study": (
            [*record, "single-fsm-vs-mpd", "--out", str(tmp / "o")],
            2,
            "did you mean single-fsm-vs-mdp?",
        ),
    }


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli-errors")
    return tmp, _cases(tmp)


NAMES = [
    "record --out is a file",
    "demo --out is a file",
    "analyze --out is a file",
    "render --out under a file",
    "analyze with nothing recorded",
    "render --fps 0",
    "render --every 0",
    "render --every -1",
    "render --scale 0",
    "ls --limit -1",
    "import-npz garbage",
    "import-npz cut short",
    "--trials 10**12",
    "steps 10**12",
    "perception 10**6",
    "c_max 10**6",
    "MCTS iterations 10**12",
    "battery 10**9 for an MDP",
    "7x7 map with 24 food for an MDP",
    "3000x1500 map",
    "map /dev/zero",
    "map /etc/passwd",
    "map ../outside.txt",
    "map a FIFO",
    "study nested 5000 deep",
    "study a FIFO",
    "validate on no episodes",
    "verify on no episodes",
    "a misspelled study",
    "pomdp states: 0",
    "pomdp states: -3",
    "pomdp states: 10**11",
    "pomdp actions: 0",
    "pomdp observations: 0",
    "pomdp not UTF-8",
    "pomdp policy of another model",
    "pomdp policy not finite",
    "pomdp policy action unknown",
]


@pytest.mark.parametrize("name", NAMES)
def test_a_bad_command_ends_in_one_line(cases, name, capsys):
    tmp, table = cases
    argv, code, phrase = table[name]
    before = sorted(tmp.rglob("*"))
    try:
        got = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        got = exc.code
    err = capsys.readouterr().err
    assert got == code, (name, got, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert phrase in err, (phrase, err)
    assert sorted(tmp.rglob("*")) == before, f"{name} left files behind"


def test_every_case_is_listed(cases):
    assert sorted(NAMES) == sorted(cases[1])


def test_disk_full_is_one_line_and_keeps_what_was_committed(tmp_path, capsys, monkeypatch):
    """ENOSPC while committing: exit 3, the cause and what to do, the episodes committed before kept."""
    import record.run.engines as engines

    real = engines.commit_episodes
    calls = {"n": 0}

    def commit(partials):
        if not partials:
            return []
        calls["n"] += 1
        if calls["n"] > 1:
            raise OSError(errno.ENOSPC, "No space left on device", str(partials[0]))
        return real(partials)

    monkeypatch.setattr(engines, "COMMIT_SECONDS", 0.0)  # commit after every trial
    monkeypatch.setattr(engines, "commit_episodes", commit)
    code = main(
        [
            "record",
            "single-fsm-vs-mdp",
            "--arms",
            "fsm-T0",
            "--trials",
            "5",
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(tmp_path),
        ]
    )
    err = capsys.readouterr().err
    assert code == 3 and err.count("\n") == 1, err
    assert "no space left on its device" in err and "every episode committed so far is intact" in err
    assert len(list(tmp_path.rglob("*.mcap"))) == 1


def test_a_closed_pipe_ends_quietly(tmp_path):
    from tests.support.episodes import write_episode

    for k in range(30):
        write_episode(tmp_path / f"e{k}.mcap", n=3, episode_id=f"s/g-c/{k:06d}", trial=k, spawn_key=[0, k])
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        f"{sys.executable} -m groundhog datasets validate {tmp_path} | head -1",
        shell=True,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.stdout.count("\n") == 1
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr


def test_a_run_that_cannot_fit_on_the_disk_is_refused_before_it_starts(tmp_path, capsys, monkeypatch):
    from collections import namedtuple

    import record.run.runner as runner

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(runner.shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 10**5, 10**5))
    code = main(
        [
            "record",
            "single-fsm-vs-mdp",
            "--arms",
            "fsm-T0",
            "--trials",
            "500",
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(tmp_path),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "the 500 episodes to record need about 7.6 MB, but" in err and "kB are free under" in err
    assert "choose another --out, or record fewer --trials (or in shards, --shard)" in err  # the CLI's spelling
    assert not list(tmp_path.rglob("*.mcap*"))


def test_workers_beyond_the_memory_available_are_fewer_and_said(tmp_path, capsys, monkeypatch):
    import record.run.runner as runner

    argv = ["record", "single-fsm-vs-mdp", "--arms", "fsm-T0", "--trials", "4", "--no-progress"]
    assert main([*argv, "--workers", "1", "--out", str(tmp_path / "one")]) == 0
    capsys.readouterr()
    monkeypatch.setattr(runner, "available_memory", lambda: 2 * runner.WORKER_BYTES + 1)
    assert main([*argv, "--workers", "4", "--out", str(tmp_path / "four")]) == 0
    err = capsys.readouterr().err
    assert "groundhog: warning: 4 workers need about 800.0 MB of memory" in err and "recording with 1" in err, err
    assert "ask for fewer --workers" in err, err  # the CLI's spelling of the parameter
    one, four = (sorted(p.read_bytes() for p in (tmp_path / d).rglob("*.mcap")) for d in ("one", "four"))
    assert one == four and len(one) == 4


def test_what_used_to_pass_in_silence_is_said(tmp_path, capsys):
    """Analysing fewer trials than the study's says which --trials matches; --foxglove over episodes
    already present says they were kept without the topics; the catalog is readable like the episodes."""
    out = str(tmp_path)
    record = ["record", "single-fsm-vs-mdp", "--trials", "2", "--workers", "1", "--no-progress", "--out", out]
    assert main(record) == 0
    capsys.readouterr()
    assert main(["analyze", "single-fsm-vs-mdp", "--no-figures", "--out", out]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fewer than the 1000 trials expected" in err and "pass --trials 2" in err, err
    assert main([*record, "--foxglove"]) == 0
    err = capsys.readouterr().err
    assert "already present were kept as they are" in err and "Foxglove topics" in err, err
    assert main(["datasets", "ls", out]) == 0
    catalog = tmp_path / ".groundhog" / "catalog.parquet"
    episode = next(tmp_path.rglob("*.mcap"))
    assert catalog.stat().st_mode & 0o777 == 0o644 and catalog.stat().st_mode & 0o044 == episode.stat().st_mode & 0o044


def test_every_package_error_is_one_root_caught_in_one_place(capsys, monkeypatch):
    """policies, record, analyze and replay errors all derive from GroundhogError, which main()
    turns into one line and exit 2 — a ModelError from deep in a solver included."""
    import analyze.errors
    import policies.errors
    import record.errors
    import replay.errors
    from policies.errors import GroundhogError, ModelError

    roots = [
        analyze.errors.AnalyzeError,
        policies.errors.ModelError,
        record.errors.RecordError,
        replay.errors.ReplayError,
    ]
    assert all(issubclass(r, GroundhogError) for r in roots)
    import record.importers

    def read(*args, **kwargs):
        raise ModelError("observation 3 has probability 0 after action 1 from this belief")

    monkeypatch.setattr(record.importers, "read_pomdp", read)
    assert main(["pomdp", "solve", "x.pomdp", "--out", "x.alpha"]) == 2
    err = capsys.readouterr().err
    assert err == "groundhog: error: observation 3 has probability 0 after action 1 from this belief\n"


def test_analysis_uses_exactly_the_trials_asked_for(tmp_path, capsys):
    """After 4 trials per arm are recorded, `analyze --trials 2` rests on trials 0 and 1 alone and says so."""
    out = str(tmp_path)
    argv = ["record", "single-fsm-vs-mdp", "--arms", "fsm", "--trials", "4", "--workers", "1", "--no-progress"]
    assert main([*argv, "--out", out]) == 0
    capsys.readouterr()
    assert main(["analyze", "single-fsm-vs-mdp", "--trials", "2", "--no-figures", "--out", out]) == 0
    said = capsys.readouterr().out
    assert "6 episodes analysed (2 trials of each of 3 arms; 2 expected)" in said, said
    import csv

    rows = csv.DictReader((tmp_path / "single-fsm-vs-mdp" / "reports" / "statistics.csv").open())
    assert {r["arm"]: r["n"] for r in rows} == {f"fsm-T{k}": "2" for k in range(3)}


def test_analyze_says_how_many_trials_it_found_and_keeps_its_warnings_short(tmp_path, capsys):
    """Issue 25, point 5: 'trials 0–999 of each arm' was printed when 2 per arm existed; a warning
    listed every arm on one line."""
    out = str(tmp_path)
    argv = ["record", "single-fsm-vs-mdp", "--trials", "2", "--workers", "1", "--no-progress"]
    assert main([*argv, "--arms", "fsm", "mdp", "--out", out]) == 0
    capsys.readouterr()
    assert main(["analyze", "single-fsm-vs-mdp", "--no-figures", "--out", out]) == 0
    captured = capsys.readouterr()
    assert "12 episodes analysed (2 trials of each of 6 arms; 1000 expected)" in captured.out, captured.out
    warning = next(line for line in captured.err.splitlines() if "fewer than the 1000 trials" in line)
    assert warning.count(": 2") == 6 and "more" not in warning
    from groundhog.study_commands import _some

    assert _some([f"arm-{k}" for k in range(40)]) == "arm-0, arm-1, arm-2, arm-3, arm-4, arm-5 and 34 more"


def test_a_service_that_refuses_is_not_called_a_file_system_error(monkeypatch, capsys, tmp_path):
    """Issue 25, point 5: a Ray authentication failure (ConnectionError, an OSError) was reported as
    'writing under OUT: …' with the file-system exit code 3."""
    import record.run

    def refuse(*_args, **_kwargs):
        raise ConnectionError("Permission denied (publickey) while joining the cluster at 10.0.0.1:6379")

    monkeypatch.setattr(record.run, "record_study", refuse)
    code = main(["record", "single-fsm-vs-mdp", "--out", str(tmp_path), "--trials", "1"])
    err = capsys.readouterr().err
    assert code == 4 and "a service refused or could not be reached: Permission denied" in err, err
    assert "writing under" not in err


def test_a_misspelled_study_or_kind_gets_a_did_you_mean(tmp_path, capsys):
    """Issue 25, point 8: case differences (`Single-FSM-vs-MDP`) and a policy `kind` are suggested."""
    assert main(["record", "Single-FSM-vs-MDP", "--out", str(tmp_path)]) == 2
    assert "did you mean single-fsm-vs-mdp?" in capsys.readouterr().err
    study = tmp_path / "s.toml"
    text = (STUDIES / "single-fsm-vs-mdp.toml").read_text().replace('kind = "mdp", model', 'kind = "MDP", model')
    study.write_text(text)
    assert main(["record", str(study), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "expected one of fsm, mdp, mm-mdp, mcts, external; did you mean mdp?" in err and "policy.kind" in err, err
