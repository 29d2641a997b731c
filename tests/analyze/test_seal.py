"""Derived files that came with a dataset are not trusted: a catalog or tables this user did not
write (no valid seal) are rebuilt from the episodes before anything uses them."""

from __future__ import annotations

import json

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
