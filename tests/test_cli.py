"""The ``groundhog`` command line: help, clear errors, validation output."""

from __future__ import annotations

import shutil

import pytest

from groundhog.cli import main
from policies import HomeArea
from tests.support.episodes import write_episode


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["record", "--help"],
        ["analyze", "--help"],
        ["datasets", "validate", "--help"],
        ["datasets", "import-ros2", "--help"],
        ["datasets", "import-npz", "--help"],
        ["demo", "--help"],
        ["bench", "--help"],
    ],
)
def test_help_explains_itself(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: groundhog" in out


def test_config_error_is_one_line_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('reproduces = "Table 4.5.2"\ntitle = "x"\nseed = "one"\n')
    assert main(["record", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("groundhog: error: ") and "Traceback" not in err
    assert "bad.toml" in err and "Expected `int`, got `str` - at `$.seed`" in err


def test_unknown_study_name(capsys):
    assert main(["analyze", "no-such-study"]) == 2
    assert "no study file and no bundled study" in capsys.readouterr().err


def test_studies_lists_bundled_studies(capsys):
    assert main(["studies"]) == 0
    out = capsys.readouterr().out
    assert "single-fsm-vs-mdp" in out and "Table 4.7.2" in out


def test_validate_prints_one_line_per_bad_file(tmp_path, capsys):
    good = write_episode(tmp_path / "good.mcap", n=5)
    bad = tmp_path / "bad.mcap"
    shutil.copy(good, bad)
    bad.write_bytes(bad.read_bytes()[:-50])
    partial = write_episode(tmp_path / "crashed.mcap", n=300, finish=False, chunk_size=512)
    assert main(["datasets", "validate", str(tmp_path), "--quiet"]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3
    assert lines[0].startswith(str(bad)) and ("truncated" in lines[0] or "ends" in lines[0])
    assert lines[1].startswith(str(partial)) and "complete steps recoverable" in lines[1]
    assert lines[2] == "1 valid, 2 invalid or incomplete"
    assert main(["datasets", "validate", str(partial), "--salvage"]) == 1
    assert "salvaged" in capsys.readouterr().out
    assert main(["datasets", "validate", str(tmp_path / "crashed.mcap")]) == 0


def test_record_and_analyze_from_the_command_line(tmp_path, capsys):
    assert (
        main(
            [
                "record",
                "single-fsm-vs-mdp",
                "--out",
                str(tmp_path),
                "--trials",
                "3",
                "--arms",
                "mdp",
                "fsm",
                "--workers",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    assert "18 recorded" in capsys.readouterr().out
    assert main(["analyze", "single-fsm-vs-mdp", "--out", str(tmp_path), "--trials", "3", "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "percent_change.md" in out
    assert (tmp_path / "single-fsm-vs-mdp" / "reports" / "percent_change.csv").exists()


def test_import_commands(tmp_path, capsys):
    import numpy as np

    from tests.record.test_ros2_bag import _bag

    bag, _, _ = _bag(tmp_path, steps=60)
    assert main(["datasets", "import-ros2", str(bag), "--out", str(tmp_path / "out"), "--arm", "air"]) == 0
    out = capsys.readouterr().out
    assert "run.mcap: 1 episode(s)" in out and "trials: 1" in out
    assert main(["datasets", "validate", str(tmp_path / "out" / "real")]) == 0
    assert main(["datasets", "import-ros2", str(bag), "--out", str(tmp_path / "out"), "--arm", "air"]) == 2
    assert "exists; import into another arm" in capsys.readouterr().err
    assert main(["datasets", "import-ros2", str(bag), "--trial-gap", "1"]) == 2
    assert "trial_gap (1.0 s) must be longer than settle" in capsys.readouterr().err

    shape = (3, 1)
    ints = np.ones(shape, int)
    np.savez(
        tmp_path / "f24.npz",
        num_food_retrieved=ints,
        num_times_home_visited=ints,
        total_distance_traversed=ints,
        total_reward=np.ones(shape),
        battery_died=np.zeros(shape, bool),
    )
    assert (
        main(["datasets", "import-npz", str(tmp_path / "f24.npz"), "--out", str(tmp_path / "out"), "--steps", "300"])
        == 0
    )
    assert "f24.npz: 3 episode(s)" in capsys.readouterr().out
    assert main(["datasets", "validate", str(tmp_path / "out" / "legacy"), "--quiet"]) == 0
    assert "3 valid, 0 invalid" in capsys.readouterr().out


def test_verify_a_directory_in_parallel(tmp_path, capsys, fsm_vs_mdp):
    from record.run import RunOptions, record_study

    record_study(fsm_vs_mdp, out=tmp_path, trials=3, run=RunOptions(workers=1, progress=False))
    assert main(["replay", "verify", str(tmp_path), "--workers", "2", "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == f"{3 * len(fsm_vs_mdp.arms)} reproduced, 0 differ or cannot be verified"


def test_validate_finds_every_defect_of_a_broken_corpus(tmp_path, capsys, monkeypatch):
    """Issue 6 acceptance 1: each deliberately broken file gets one line naming its defect."""
    import msgspec
    from mcap.reader import make_reader

    import record.episode.schema as schema_module
    from record.episode import EpisodeWriter, summarize
    from tests.support.episodes import info, steps

    corpus = tmp_path / "corpus"
    good = [
        write_episode(corpus / f"good-{k}.mcap", n=20, episode_id=f"s/g-c/{k:06d}", trial=k, spawn_key=[0, k])
        for k in range(3)
    ]
    truncated = write_episode(corpus / "truncated.mcap", n=40, episode_id="s/b/000000")
    truncated.write_bytes(truncated.read_bytes()[:-300])
    bad_crc = write_episode(corpus / "bad-crc.mcap", n=40, episode_id="s/b/000001")
    with open(bad_crc, "rb") as f:
        start = make_reader(f).get_summary().chunk_indexes[0].chunk_start_offset
    data = bytearray(bad_crc.read_bytes())
    data[start + 9 + 24] ^= 0x55
    bad_crc.write_bytes(bytes(data))
    _name, typ = schema_module.TOPICS["/step"]
    monkeypatch.setitem(schema_module.TOPICS, "/step", ("groundhog.foraging.Step/9", typ))
    version = write_episode(corpus / "schema-version.mcap", n=3, episode_id="s/b/000002")
    monkeypatch.undo()

    def craft(name, episode_id, messages, *, summary=True):
        path = corpus / name
        ep_info = info(steps=3, episode_id=episode_id)
        attachments = {"scenario.toml": ("a", b""), "map.txt": ("b", b"H\n")}
        with EpisodeWriter(path, ep_info, attachments=attachments) as w:
            for t, data in messages:
                channel = w._channel("/step", steps(1)[0])
                w._writer.add_message(channel, t * 1_000_000_000, data)
            if summary:
                all_steps = steps(3)
                final = [(a.x, a.y, a.has_food, a.battery) for a in all_steps[-1].agents]
                return w.finish(summarize(all_steps, [], final, HomeArea([])))
            w._writer.finish()
            w._stream.close()
            return w.partial.rename(path)

    enc = msgspec.json.encode
    three = steps(3)
    violating = craft(
        "violating.mcap", "s/b/000003", [(s.step, enc(s).replace(b'"battery":9', b'"battery":"x"', 1)) for s in three]
    )
    no_summary = craft("no-summary.mcap", "s/b/000004", [(s.step, enc(s)) for s in three], summary=False)
    gap = [three[0], three[1], msgspec.structs.replace(three[2], step=3)]
    non_contiguous = craft("non-contiguous.mcap", "s/b/000005", [(k, enc(s)) for k, s in enumerate(gap)])
    duplicate = corpus / "zz-duplicate.mcap"
    shutil.copy(good[0], duplicate)

    assert main(["datasets", "validate", str(corpus), "--quiet"]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    by_file = {line.split(":", 1)[0]: line for line in lines[:-1]}
    expected = {
        truncated: ("ends inside a record", "before its footer", "truncated"),
        bad_crc: ("CRC mismatch",),
        version: ("Step/9' is not supported",),
        violating: ("Expected `int`, got `str`",),
        no_summary: ("no 'summary' record",),
        non_contiguous: ("steps are not contiguous",),
        duplicate: ("duplicate episode id 's/g-c/000000'",),
    }
    assert set(by_file) == {str(p) for p in expected}, lines
    for path, reasons in expected.items():
        assert any(r in by_file[str(path)] for r in reasons), by_file[str(path)]
    assert lines[-1] == "3 valid, 7 invalid or incomplete"


def test_text_from_a_dataset_cannot_drive_the_terminal(tmp_path, capsys):
    """A file name (or any text from a dataset) with control characters prints them as escapes."""
    evil = tmp_path / "evil\x1b[2J\n.mcap"
    write_episode(evil, n=5, episode_id="s/g-c/000000")
    assert main(["datasets", "validate", str(evil)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\\x1b[2J\\n.mcap" in out
    assert out.count("\n") == 2  # the file's line and the total
    assert main(["datasets", "info", str(evil)]) == 0
    assert "\x1b" not in capsys.readouterr().out
