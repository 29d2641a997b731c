"""A study recorded across a two-node Ray cluster is byte-identical to a local run.

The test starts a real cluster on this machine — a head node and a second node joined with
``ray start --address`` (one CPU each, so two concurrent batches must use both), records through
``RAY_ADDRESS`` as a lab cluster would, and stops both nodes afterwards.
"""

from __future__ import annotations

import os
import secrets
import shutil
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from record.config import load_study
from record.run import RunOptions, record_study
from tests.conftest import STUDIES

pytest.importorskip("ray", reason="Ray is an optional extra (pip install '.[ray]'); the test extra installs it")
#: A local ray.init() connects to a cluster that `ray start` left on this machine: the Ray tests
#: share one xdist process and never overlap.
pytestmark = pytest.mark.xdist_group("processes")

ARMS = {"single-fsm-vs-mdp": ["fsm-T1", "mdp-T0"], "swarm-map-d": ["ate-d"]}


def _ray_cli() -> str:
    beside = Path(sys.executable).with_name("ray")
    found = str(beside) if beside.exists() else shutil.which("ray")
    if found is None:
        pytest.skip("the `ray` command is not installed beside this Python")
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _files(root: Path) -> dict[Path, bytes]:
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*.mcap"))}


def _record(out: Path, **kw) -> dict[Path, bytes]:
    for name, arms in ARMS.items():
        record_study(
            load_study(STUDIES / f"{name}.toml"), out=out, trials=6, arms=arms, run=RunOptions(progress=False, **kw)
        )
    return _files(out)


@pytest.fixture
def cluster(monkeypatch) -> Iterator[str]:
    """A head and a second node; Ray's token authentication on, the token shared through the
    environment as docs/scale-out.md tells a lab to do."""
    cli, port = _ray_cli(), _free_port()
    monkeypatch.setenv("RAY_AUTH_MODE", "token")
    monkeypatch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    env = dict(os.environ)
    common = ["--num-cpus=1", "--object-store-memory=100000000", "--disable-usage-stats"]
    address = f"127.0.0.1:{port}"
    try:
        subprocess.run(
            [
                cli,
                "start",
                "--head",
                f"--port={port}",
                "--node-ip-address=127.0.0.1",
                "--include-dashboard=false",
                *common,
            ],
            check=True,
            env=env,
            timeout=120,
            capture_output=True,
        )
        subprocess.run(
            [cli, "start", f"--address={address}", "--node-ip-address=127.0.0.1", *common],
            check=True,
            env=env,
            timeout=120,
            capture_output=True,
        )
        yield address
    finally:
        subprocess.run([cli, "stop", "--force"], env=env, timeout=120, capture_output=True)


_PROBE = """
import ray, time
ray.init(include_dashboard=False, log_to_driver=False)  # RAY_ADDRESS: the cluster
print(sum(1 for n in ray.nodes() if n["Alive"]))

@ray.remote(num_cpus=1)
def where(_):
    time.sleep(1.0)
    return ray.get_runtime_context().get_node_id()

print(len(set(ray.get([where.remote(i) for i in range(2)]))))
"""


@pytest.mark.slow
def test_a_two_node_ray_cluster_records_the_same_episodes_as_one_process(cluster, tmp_path, monkeypatch) -> None:
    """Clients are new processes, as on a lab cluster: the token and address come from their environment."""
    local = _record(tmp_path / "local", workers=1)
    monkeypatch.setenv("RAY_ADDRESS", cluster)
    probe = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=300)
    assert probe.returncode == 0, probe.stderr[-2000:]
    assert probe.stdout.split()[-2:] == ["2", "2"]  # two live nodes; two one-CPU tasks ran on both
    out = tmp_path / "cluster"
    for name, arms in ARMS.items():
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "groundhog",
                "record",
                name,
                "--trials",
                "6",
                "--arms",
                *arms,
                "--engine",
                "ray",
                "--workers",
                "2",
                "--out",
                str(out),
                "--no-progress",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 0, done.stderr[-2000:]
    assert _files(out) == local
    assert len(local) == 18
