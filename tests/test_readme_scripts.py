"""The README's and docs/datasets.md's dataset examples, saved verbatim as scripts, run with no
``__main__`` guard — as a file and read from stdin — on a fresh dataset big enough for parallel
validation (issue 25, point 1)."""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys

import pytest

from tests.conftest import REPO

_BLOCK = re.compile(r"```python\n(.*?)```", re.S)


def _blocks() -> list[pytest.ParameterSet]:
    out = []
    for doc in ("README.md", "docs/datasets.md"):
        for k, code in enumerate(_BLOCK.findall((REPO / doc).read_text(encoding="utf-8"))):
            if "open_dataset" not in code:
                continue
            missing = [
                m for m in re.findall(r"^(?:from|import) (\w+)", code, re.M) if importlib.util.find_spec(m) is None
            ]
            marks = [pytest.mark.skip(reason=f"needs {', '.join(missing)}, not a dependency")] if missing else []
            if doc != "README.md":  # the quick loop runs the README's block; the default run every one
                marks.append(pytest.mark.slow)
            out.append(pytest.param(code, id=f"{doc}#{k}", marks=marks))
    return out


@pytest.fixture(scope="module")
def swarm_arm(tmp_path_factory):
    """A few trials of the swarm arm the Hugging Face and PyTorch examples select (``ate-b`` of
    swarm-both-ambiguities), so those examples have rows to work on."""
    from record import load_study, resolve_study
    from record.run import RunOptions, record_study

    out = tmp_path_factory.mktemp("swarm")
    study = load_study(resolve_study("swarm-both-ambiguities"))
    record_study(study, out=out, trials=3, arms=["ate-b"], run=RunOptions(workers=1, progress=False))
    return out


@pytest.fixture
def fresh(tmp_path, recorded_fsm_vs_mdp, swarm_arm):
    """A copy of a recorded study (360 episodes) and of a swarm arm that no catalog has seen."""
    shutil.copytree(recorded_fsm_vs_mdp, tmp_path / "out", ignore=shutil.ignore_patterns(".groundhog"))
    shutil.copytree(swarm_arm, tmp_path / "out", ignore=shutil.ignore_patterns(".groundhog"), dirs_exist_ok=True)
    assert sum(1 for _ in (tmp_path / "out").rglob("*.mcap")) >= 200
    return tmp_path


@pytest.mark.parametrize("code", _blocks())
@pytest.mark.parametrize("how", ["file", pytest.param("stdin", marks=pytest.mark.slow)])
def test_a_documented_dataset_example_runs_as_a_plain_script(fresh, code, how):
    script = fresh / "example.py"
    script.write_text(code, encoding="utf-8")
    if how == "file":
        done = subprocess.run([sys.executable, str(script)], cwd=fresh, capture_output=True, text=True, timeout=600)
    else:
        done = subprocess.run([sys.executable, "-"], input=code, cwd=fresh, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    assert (fresh / "out" / ".groundhog").exists()  # the catalog was built, in parallel workers
