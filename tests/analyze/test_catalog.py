"""The dataset catalog behind ``groundhog datasets ls``: current rows, never stale ones."""

from __future__ import annotations

import os
import shutil

import pytest

from analyze.datasets.catalog import catalog_path, ls, refresh
from analyze.errors import AnalyzeError
from groundhog.cli import main
from record.run import RunOptions, record_study


@pytest.fixture
def root(tmp_path, fsm_vs_mdp):
    record_study(
        fsm_vs_mdp, out=tmp_path, trials=3, arms=["fsm-T0", "mdp-T2"], run=RunOptions(workers=1, progress=False)
    )
    return tmp_path


def test_ls_lists_every_episode_and_filters(root):
    columns, rows = ls(root)
    assert columns[:3] == ["study", "arm", "trial"] and len(rows) == 6
    assert {r[1] for r in rows} == {"fsm-T0", "mdp-T2"} and all(r[columns.index("status")] == "ok" for r in rows)
    _, stuck = ls(root, where="arm = 'mdp-T2' AND U_total = -1943")
    assert len(stuck) == 3
    with pytest.raises(AnalyzeError, match=r"`where` .*columns: path, size"):
        ls(root, where="no_such_column > 1")


def test_the_catalog_follows_every_change(root):
    first = refresh(root)
    assert first.added == 6 and catalog_path(root).exists()
    again = refresh(root)
    assert (again.kept, again.added, again.reread, again.dropped) == (6, 0, 0, 0)
    arm = root / "single-fsm-vs-mdp" / "episodes" / "fsm-T0"
    files = sorted(arm.glob("*.mcap"))
    os.utime(files[0], ns=(1, 1))  # touched, same bytes: kept after the hash confirms it
    files[1].write_bytes(files[1].read_bytes()[:-50])  # damaged
    files[2].unlink()  # removed
    shutil.copy(files[0], arm / "trial-000009.mcap.partial")  # a new (unfinished) file
    r = refresh(root)
    assert (r.kept, r.reread, r.dropped, r.added) == (4, 1, 1, 1)
    columns, rows = ls(root)
    by_path = {row[columns.index("path")]: row for row in rows}
    status = columns.index("status")
    assert by_path[str(files[1].relative_to(root))][status] == "invalid"
    assert str(files[2].relative_to(root)) not in by_path
    assert by_path[str((arm / "trial-000009.mcap.partial").relative_to(root))][status] == "incomplete"
    assert len(rows) == 6


def test_cli_ls_and_info(root, capsys):
    assert main(["datasets", "ls", str(root), "--where", "arm = 'fsm-T0'"]) == 0
    out = capsys.readouterr().out
    assert "3 episode(s)" in out and "fsm-T0" in out
    episode = sorted((root / "single-fsm-vs-mdp" / "episodes" / "mdp-T2").glob("*.mcap"))[0]
    assert main(["datasets", "info", str(episode)]) == 0
    out = capsys.readouterr().out
    assert "episode_id: single-fsm-vs-mdp/mdp-T2/000000" in out
    assert "/step: 100 messages, schema groundhog.foraging.Step/1" in out
    assert "U -1943.0" in out


#: Filters an attacker would try: statements, sub-queries, file readers, settings, comments.
HOSTILE_WHERE = [
    "1=1; COPY (SELECT 1) TO 'x.csv'; --",
    "1=0 UNION ALL SELECT line, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL FROM read_csv('/etc/passwd')",
    "1=1; ATTACH 'evil.db' AS e; --",
    "1=1; INSTALL httpfs; --",
    "1=1; LOAD httpfs; --",
    "1=1; SET enable_external_access = true; --",
    "1=1; PRAGMA database_list; --",
    "1=1; CREATE TABLE t AS SELECT 1; --",
    "1=1; DROP TABLE catalog; --",
    "1=1; EXPORT DATABASE 'dump'; --",
    "1=1; CALL pragma_version(); --",
    "EXISTS (SELECT * FROM read_csv('/etc/passwd'))",
    "trial IN (SELECT 1)",
    "(SELECT count(*) FROM glob('/*')) > 0",
    "read_text('/etc/passwd') IS NOT NULL",
    "read_blob('/etc/passwd') IS NOT NULL",
    "length(getenv('HOME')) > 0",
    "current_setting('enable_external_access') = 'true'",
    "trial > 1) OR (1=1",
    "trial > 1)); SELECT 1; --",
    "1=1 ORDER BY 1; --",
    "1=1 LIMIT 1",
    "trial > 1, arm = 'x'",
    "arm = 'x' UNION SELECT * FROM catalog",
    "no_such_column > 1",
    "sha256 = sha256 WITH x AS (SELECT 1)",
    "1=1\x00; COPY (SELECT 1) TO 'y.csv'",
    "U_total > (VALUES (1))",
    "arm = 'x'; DELETE FROM catalog",
    "len((FROM catalog SELECT path)) > 0",
    "list_value(1) = [1] /* */; COPY catalog TO 'z.parquet'",
    "trial = 1 INTERSECT SELECT 1",
]


@pytest.mark.parametrize("where", HOSTILE_WHERE)
def test_a_hostile_filter_is_refused_or_harmless(root, where, monkeypatch, tmp_path_factory):
    cwd = tmp_path_factory.mktemp("cwd")
    monkeypatch.chdir(cwd)
    ls(root)
    before = sorted(p for p in root.rglob("*"))
    try:
        _columns, rows = ls(root, where=where)
    except AnalyzeError as exc:
        assert "`where`" in str(exc)  # refused, naming the parameter
    else:
        assert len(rows) <= 6 and all(len(r) == 10 for r in rows)  # only catalog rows, only its columns
    assert not list(cwd.iterdir()), "a filter wrote a file"
    after = sorted(p for p in root.rglob("*"))
    assert after == before


def test_a_read_only_dataset_is_listed_with_its_catalog_kept_elsewhere(root, monkeypatch, capsys, tmp_path_factory):
    """A root that cannot be written (a read-only mount, a shared drive): nothing is written under it;
    the catalog goes to the Groundhog cache folder and the command says so."""
    import errno
    import pathlib

    cache = tmp_path_factory.mktemp("cache")
    monkeypatch.setenv("GROUNDHOG_CACHE", str(cache))
    shutil.rmtree(root / ".groundhog", ignore_errors=True)
    real_mkdir, real_open = pathlib.Path.mkdir, os.open

    def inside(p) -> bool:
        return pathlib.Path(p).resolve().is_relative_to(root.resolve())

    def mkdir(self, *args, **kwargs):
        if inside(self):
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real_mkdir(self, *args, **kwargs)

    def open_(path, flags, *args, **kwargs):
        if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and inside(path):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, *args, **kwargs)

    real_access = os.access

    def access(path, mode, *args, **kwargs):
        return not (mode & os.W_OK and inside(path)) and real_access(path, mode, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    monkeypatch.setattr(os, "open", open_)
    monkeypatch.setattr(os, "access", access)
    before = sorted(p for p in root.rglob("*"))
    assert main(["datasets", "ls", str(root)]) == 0
    captured = capsys.readouterr()
    assert "is read-only: its catalog is kept in" in captured.err and str(cache) in captured.err
    assert "6 episode(s)" in captured.out
    assert sorted(p for p in root.rglob("*")) == before
    assert main(["datasets", "split", str(root), "--seed", "1"]) == 0
    assert sorted(p for p in root.rglob("*")) == before
    assert list((cache / "catalogs").glob("*/splits/split.parquet"))
