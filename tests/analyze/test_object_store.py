"""A study's tables written to and analysed from an S3-compatible endpoint (moto's server, on localhost)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import polars as pl
import pytest

from analyze import AnalyzeError, ObjectStore, analyze_study
from record import load_study, resolve_study
from record.episode import StudyLayout
from record.run import RunOptions, record_study

moto_server = pytest.importorskip("moto.server", reason="moto[server] is in the test extra")

ARMS = ["fsm-T0", "mdp-T0", "fsm-T2", "mdp-T2"]


@pytest.fixture
def endpoint(monkeypatch) -> Iterator[str]:
    server = moto_server.ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    url = f"http://{host}:{port}"
    for key, value in {
        "AWS_ACCESS_KEY_ID": "groundhog",
        "AWS_SECRET_ACCESS_KEY": "groundhog-secret",
        "AWS_REGION": "us-east-1",
        "AWS_ENDPOINT_URL": url,
    }.items():
        monkeypatch.setenv(key, value)
    import pyarrow.fs

    pyarrow.fs.S3FileSystem(
        endpoint_override=f"{host}:{port}", scheme="http", region="us-east-1", allow_bucket_creation=True
    ).create_dir("lab")
    try:
        yield url
    finally:
        server.stop()


def _csv(path: Path) -> str:
    return path.read_text(encoding="utf-8")


@pytest.mark.slow
def test_tables_written_to_s3_give_the_same_analysis_as_the_local_ones(endpoint, tmp_path: Path) -> None:
    study = load_study(resolve_study("single-fsm-vs-mdp"))
    local = tmp_path / "local"
    record_study(study, out=local, trials=6, arms=ARMS, run=RunOptions(progress=False))
    here = analyze_study(study, out=local, trials=6, figures=False)
    store = ObjectStore("s3://lab/groundhog")
    assert store.upload(StudyLayout.of(local, study.name), ARMS) > 0

    elsewhere = tmp_path / "elsewhere"  # another machine: no episodes, only the store
    there = analyze_study(study, out=elsewhere, trials=6, figures=False, tables_from=store, report=True)
    for name in ("statistics.csv", "percent_change.csv"):
        assert _csv(there.reports / name) == _csv(here.reports / name)
    assert there.used == here.used == 24
    assert (there.reports / "report.html").exists()

    # any Parquet reader takes the store as it is: polars, hive partitions and all
    steps = pl.scan_parquet(
        "s3://lab/groundhog/single-fsm-vs-mdp/tables/steps/*/*.parquet",
        hive_partitioning=True,
        storage_options={"aws_endpoint_url": endpoint, "aws_allow_http": "true"},
    )
    local_steps = pl.scan_parquet(
        str(local / study.name / "tables" / "steps" / "*" / "*.parquet"), hive_partitioning=True
    )
    key = ["arm", "trial", "step", "agent"]
    assert steps.sort(key).collect().equals(local_steps.sort(key).collect())


@pytest.mark.slow
def test_the_cli_copies_the_tables_and_analyses_them_from_the_store(endpoint, tmp_path: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "groundhog", *args], capture_output=True, text=True, timeout=300)

    out = tmp_path / "out"
    assert (
        run(
            "record", "single-fsm-vs-mdp", "--trials", "3", "--arms", "T0", "--out", str(out), "--no-progress"
        ).returncode
        == 0
    )
    done = run(
        "analyze",
        "single-fsm-vs-mdp",
        "--trials",
        "3",
        "--out",
        str(out),
        "--no-figures",
        "--tables-to",
        "s3://lab/cli",
    )
    assert done.returncode == 0, done.stderr
    assert "tables → s3://lab/cli/single-fsm-vs-mdp/tables (3 arms" in done.stdout
    again = run(
        "analyze",
        "single-fsm-vs-mdp",
        "--trials",
        "3",
        "--out",
        str(tmp_path / "b"),
        "--no-figures",
        "--tables-from",
        "s3://lab/cli",
    )
    assert again.returncode == 0, again.stderr
    report = tmp_path / "b" / "single-fsm-vs-mdp" / "reports" / "statistics.csv"
    assert _csv(report) == _csv(out / "single-fsm-vs-mdp" / "reports" / "statistics.csv")
    bad = run("analyze", "single-fsm-vs-mdp", "--out", str(out), "--tables-from", "lab/cli")
    assert bad.returncode != 0 and "s3://bucket/prefix" in bad.stderr and "Traceback" not in bad.stderr


def test_a_forged_table_on_the_store_is_refused(endpoint, tmp_path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    store = ObjectStore("s3://lab/forged")
    with store.filesystem().open_output_stream(store.part("single-fsm-vs-mdp", "episodes", "fsm-T0")) as f:
        pq.write_table(pa.table({"trial": [0, 1], "U": ["a lot", "more"]}), f)
    study = load_study(resolve_study("single-fsm-vs-mdp"))
    with pytest.raises(AnalyzeError, match=r"column .* is missing or not .*: not an episodes table"):
        analyze_study(study, out=tmp_path, figures=False, tables_from=store)
    with pytest.raises(AnalyzeError, match=r"'\.\.' parts"):
        ObjectStore("s3://lab/../etc")


def test_a_missing_bucket_is_refused_before_the_analysis(endpoint, tmp_path, capsys) -> None:
    """Issue 25, point 5: `--tables-to s3://…` with no bucket failed only after the whole analysis."""
    from groundhog.cli import main

    with pytest.raises(AnalyzeError, match="s3://nowhere: no such bucket"):
        ObjectStore("s3://nowhere/tables").check_reachable()
    ObjectStore("s3://lab/tables").check_reachable()
    code = main(["analyze", "single-fsm-vs-mdp", "--out", str(tmp_path), "--tables-to", "s3://nowhere/x"])
    err = capsys.readouterr().err
    assert code != 0 and "no such bucket" in err and "no complete episode" not in err, err
