"""Derived files that came with a dataset are not trusted: a catalog or tables this user did not
write (no valid seal) are rebuilt from the episodes before anything uses them."""

from __future__ import annotations

import json
import os

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from analyze.datasets.catalog import catalog_path, refresh
from analyze.study import analyze_study
from record.episode import StudyLayout
from record.run import RunOptions, record_study
from record.seal import is_sealed, seal_path


def test_a_forged_catalog_does_not_make_a_bad_episode_ok(tmp_path, fsm_vs_mdp):
    record_study(fsm_vs_mdp, out=tmp_path, trials=2, arms=["fsm-T0"], run=RunOptions(workers=1, progress=False))
    bad = tmp_path / fsm_vs_mdp.name / "episodes" / "fsm-T0" / "trial-000001.mcap"
    bad.write_bytes(bad.read_bytes()[:-100])  # damaged
    path = refresh(tmp_path).path
    assert is_sealed(path)
    table = pq.read_table(path)
    assert table.column("status").to_pylist().count("ok") == 1
    forged = table.set_column(table.schema.get_field_index("status"), "status", pa.array(["ok"] * len(table)))
    pq.write_table(forged.replace_schema_metadata(table.schema.metadata), path)  # as a sender would ship it
    assert not is_sealed(path)
    refresh(tmp_path)
    assert pq.read_table(catalog_path(tmp_path)).column("status").to_pylist().count("ok") == 1
    assert is_sealed(path)
    seal_path(path).write_text("0" * 64 + "\n")  # a seal made without this user's key
    refresh(tmp_path)
    assert pq.read_table(catalog_path(tmp_path)).column("status").to_pylist().count("ok") == 1


def test_forged_tables_are_rebuilt_from_the_episodes(tmp_path, fsm_vs_mdp):
    record_study(
        fsm_vs_mdp, out=tmp_path, trials=3, arms=["fsm-T0", "mdp-T0"], run=RunOptions(workers=1, progress=False)
    )
    honest = analyze_study(fsm_vs_mdp, out=tmp_path, trials=3, figures=False, workers=1)
    layout = StudyLayout.of(tmp_path, fsm_vs_mdp.name)
    part = layout.table_part("episodes", "fsm-T0")
    table = pq.read_table(part)
    u = table.schema.get_field_index("U")
    pq.write_table(table.set_column(u, "U", pc.multiply(table.column("U"), 100)), part)
    manifest = layout.manifest("fsm-T0")
    data = json.loads(manifest.read_text())
    for entry in data["tables"]:  # the forger brings the manifest up to date, but cannot seal it
        if entry[0].startswith("episodes/"):
            entry[1:] = [part.stat().st_size, part.stat().st_mtime_ns]
    manifest.write_text(json.dumps(data))
    again = analyze_study(fsm_vs_mdp, out=tmp_path, trials=3, figures=False, workers=1)
    assert again.arms["fsm-T0"].rebuilt
    assert again.statistics["fsm-T0"].values == honest.statistics["fsm-T0"].values
    assert is_sealed(manifest)


def _same_size_forgery(path):
    """``path`` replaced as ``tar`` or ``rsync -a`` would leave a forged copy: another U_total of the
    same length in the summary record (so the same size; the data-section CRC recomputed, so every
    CRC is right), the original's modification time, a new inode."""
    import struct
    import zlib

    from record.episode import read_episode

    data = bytearray(path.read_bytes())
    text = repr(read_episode(path).summary.U_total).encode()
    field = b"U_total" + struct.pack("<I", len(text)) + text
    at = data.index(field) + len(field) - len(text)
    data[at] = ord("7") if data[at] != ord("7") else ord("8")
    data_end = data.rindex(b"\x0f\x04" + bytes(7))  # DataEnd: opcode, length 4, the CRC of all before it
    struct.pack_into("<I", data, data_end + 9, zlib.crc32(data[:data_end]))
    st = path.stat()
    copy = path.with_name("forged.tmp")
    copy.write_bytes(bytes(data))
    os.utime(copy, ns=(st.st_atime_ns, st.st_mtime_ns))
    os.replace(copy, path)
    after = path.stat()
    assert (after.st_size, after.st_mtime_ns) == (st.st_size, st.st_mtime_ns) and after.st_ino != st.st_ino
    return path


def test_a_same_size_same_mtime_replacement_of_a_sealed_episode_is_seen(tmp_path, fsm_vs_mdp):
    """Issue 26, hole 7: the catalog, the table manifests and record's own resume cache key a file by
    inode and ctime too, so a replacement that keeps size and modification time is read again."""
    from analyze.datasets.catalog import ls
    from record.episode import read_episode

    record_study(fsm_vs_mdp, out=tmp_path, trials=3, arms=["fsm-T0"], run=RunOptions(workers=1, progress=False))
    honest = analyze_study(fsm_vs_mdp, out=tmp_path, trials=3, figures=False, workers=1)
    refresh(tmp_path)
    _columns, rows = ls(tmp_path, columns=("path",), where="status <> 'ok'")
    assert rows == []
    episode = StudyLayout.of(tmp_path, fsm_vs_mdp.name).episode("fsm-T0", 1)
    original = episode.read_bytes()
    _same_size_forgery(episode)
    _columns, rows = ls(tmp_path, columns=("path", "reason"), where="status <> 'ok'")
    assert [r[0] for r in rows] == [str(episode.relative_to(tmp_path))] and "U_total" in rows[0][1]
    again = analyze_study(fsm_vs_mdp, out=tmp_path, trials=3, figures=False, workers=1)
    assert again.arms["fsm-T0"].rebuilt and [p for p, _r in again.arms["fsm-T0"].invalid] == [episode]
    assert again.arms["fsm-T0"].episodes == honest.arms["fsm-T0"].episodes - 1
    # record's resume does not skip it as already checked: the forged file is recorded again
    record_study(fsm_vs_mdp, out=tmp_path, trials=3, arms=["fsm-T0"], run=RunOptions(workers=1, progress=False))
    assert episode.read_bytes() == original and read_episode(episode).summary is not None


def test_a_resume_cache_that_came_with_a_dataset_is_not_used(tmp_path, fsm_vs_mdp):
    """``.verified`` lists what record need not read again; one it did not seal is ignored."""
    record_study(fsm_vs_mdp, out=tmp_path, trials=2, arms=["fsm-T0"], run=RunOptions(workers=1, progress=False))
    layout = StudyLayout.of(tmp_path, fsm_vs_mdp.name)
    verified = layout.verified("fsm-T0")
    assert is_sealed(verified)
    episode = layout.episode("fsm-T0", 0)
    original = episode.read_bytes()
    episode.write_bytes(original[:-50])  # damaged, then the cache forged to vouch for it
    data = json.loads(verified.read_text())
    st = episode.stat()
    data["files"][episode.name] = [st.st_size, st.st_mtime_ns, st.st_ino, st.st_ctime_ns]
    verified.write_text(json.dumps(data))
    record_study(fsm_vs_mdp, out=tmp_path, trials=2, arms=["fsm-T0"], run=RunOptions(workers=1, progress=False))
    assert episode.read_bytes() == original


def test_analysis_skips_the_content_checks_only_of_episodes_this_users_record_wrote_unchanged(tmp_path, fsm_vs_mdp):
    """The conversion reads an episode this user's `record` wrote (its sealed resume cache names the
    file's identity) without checking its content again; a file changed since — even to the same
    bytes, same size and mtime — or a cache not sealed by this user is checked in full."""
    from analyze.tables.conversion import convert
    from record.run.plan import trusted_files
    from record.run.trial import TrialContext

    record_study(fsm_vs_mdp, out=tmp_path, trials=3, arms=["mdp-T1"], run=RunOptions(workers=1, progress=False))
    layout = StudyLayout.of(tmp_path, fsm_vs_mdp.name)
    arm = fsm_vs_mdp.arm("mdp-T1")
    trusted = trusted_files(layout, TrialContext(fsm_vs_mdp.name, arm, fsm_vs_mdp.seed))
    files = sorted(layout.arm_dir("mdp-T1").glob("*.mcap"))
    assert sorted(trusted) == [f.name for f in files]
    rows = [(str(f), f.stat().st_size, f.stat().st_mtime_ns) for f in files]
    part = convert(rows, tmp_path / "a.parquet", "mdp-T1", None, trusted)
    assert part.trusted == 3 and not part.invalid and part.rows == 300
    full = convert(rows, tmp_path / "b.parquet", "mdp-T1", None, None)
    assert full.trusted == 0 and full.episodes == part.episodes  # the same rows either way
    assert pq.read_table(tmp_path / "a.parquet").equals(pq.read_table(tmp_path / "b.parquet"))
    st = files[1].stat()
    files[1].write_bytes(files[1].read_bytes())  # the same bytes written again: a new status-change time
    os.utime(files[1], ns=(st.st_atime_ns, st.st_mtime_ns))
    again = convert(rows, tmp_path / "c.parquet", "mdp-T1", None, trusted)
    assert again.trusted == 2  # that one is checked in full
    other = TrialContext(fsm_vs_mdp.name, arm, fsm_vs_mdp.seed + 1)
    assert trusted_files(layout, other) == {}  # made for another context: nothing trusted
    seal_path(layout.verified("mdp-T1")).write_text("0" * 64 + "\n")  # not sealed by this user
    assert trusted_files(layout, TrialContext(fsm_vs_mdp.name, arm, fsm_vs_mdp.seed)) == {}
