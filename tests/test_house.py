"""The layout shows the architecture: small rooms, one-way layers, faces, types checked, ruff clean."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

PACKAGES = ("policies", "record", "replay", "analyze", "envs", "groundhog")
#: What each package may import of the others (the layers, bottom up).
ALLOWED = {
    "policies": set(),
    "record": {"policies"},
    "replay": {"policies", "record"},
    "analyze": {"policies", "record", "envs"},  # envs: the environment a Minari export names
    "envs": {"policies", "record"},
    "groundhog": {"policies", "record", "replay", "analyze", "envs"},
}


def _modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py"))


def _imports(path: Path) -> list[str]:
    """Absolute module names imported by ``path`` (relative imports resolved)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    package = parts[:-1]  # the folder of a module and of a package's __init__ alike
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append(name)
            out += [f"{name}.{a.name}" for a in node.names]
    return out


def test_no_folder_holds_more_than_twelve_modules():
    folders: dict[Path, int] = {}
    for p in _modules():
        folders[p.parent] = folders.get(p.parent, 0) + 1
    crowded = {str(f.relative_to(REPO)): n for f, n in folders.items() if n > 12}
    assert not crowded


def test_layers_point_one_way():
    wrong = []
    for p in _modules():
        pkg = p.relative_to(REPO).parts[0]
        for name in _imports(p):
            top = name.split(".")[0]
            if top in PACKAGES and top != pkg and top not in ALLOWED[pkg]:
                wrong.append(f"{p.relative_to(REPO)} imports {name}")
    assert not wrong


def test_policies_import_no_world_no_mcap_and_no_files():
    for p in (REPO / "policies").rglob("*.py"):
        names = {n.split(".")[0] for n in _imports(p)}
        assert not names & {"mcap", "zstandard", "pyarrow", "polars", "duckdb", "record", "os", "pathlib"}, p


def test_reading_and_analysing_do_not_load_the_compiler_or_the_recorder():
    """Start-up of ``analyze`` with cached tables, ``validate``, ``ls``: numba and the recording
    machinery load only when a table is built or a trial is run."""
    code = (
        "import sys, analyze.study, analyze.datasets, record.episode; "
        "print(sorted(m for m in ('numba', 'record.run', 'record.worlds') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]", out.stdout


def test_pomdp_solve_starts_without_the_compiler_or_the_episode_package(tmp_path):
    """``pomdp solve`` of a small model starts in well under a second (issue 27): it loads neither
    numba (through the episode importers) nor the episode package."""
    model = REPO / "data" / "pomdp" / "tiger.95.pomdp"
    code = (
        "import sys; from groundhog.cli import main; "
        f"code = main(['pomdp', 'solve', {str(model)!r}, '--out', {str(tmp_path / 't.alpha')!r}, '--no-progress']); "
        "print(code, sorted(m for m in ('numba', 'record.episode', 'record.worlds') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip().splitlines()[-1] == "0 []", out.stdout


def test_no_module_outside_record_imports_a_private_record_module():
    private = re.compile(r"^record(\.\w+)*\._[A-Za-z]")
    offenders = [
        f"{p.relative_to(REPO)}: {name}"
        for p in _modules()
        if p.relative_to(REPO).parts[0] != "record"
        for name in _imports(p)
        if private.match(name)
    ]
    assert not offenders


def test_the_dataset_layout_is_spelled_in_one_module():
    """Folder names of a dataset and file hashes appear only in record/episode/layout.py."""
    pattern = re.compile(
        r'/ "(episodes|training|tables|reports|figures|splits|_manifests)"|"\.groundhog"|trial-\{|f"arm=\{|part-\{'
        r"|hashlib\.sha256\(\w*\.read_bytes\(\)|open\([^)]*\"rb\"\).*sha256"
    )
    offenders = []
    for p in _modules():
        if p == REPO / "record" / "episode" / "layout.py":
            continue
        for k, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{p.relative_to(REPO)}:{k}: {line.strip()}")
    assert not offenders


def _names_used(path: Path) -> set[str]:
    """Every name a module refers to (``Any`` in ``typing.Any`` or a bare ``Any``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    names |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
    return names


def _annotation(path: Path, cls: str, field: str) -> str:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == cls:
            for item in node.body:
                if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name) and item.target.id == field:
                    return ast.unparse(item.annotation)
    raise AssertionError(f"{path}: no field {cls}.{field}")


def test_the_groundhog_day_seam_is_typed():
    seam = REPO / "record" / "run" / "groundhog_day" / "virtual_agents.py"
    trial = REPO / "record" / "run" / "trial.py"
    assert "Any" not in _names_used(seam)
    assert "Any" not in _names_used(trial)
    assert _annotation(trial, "TrialContext", "virtual_agents") == "VirtualAgentsLoader | None"


def test_one_recording_entry_point():
    """``record.record_study`` records every study; ``replay`` only reads episodes back."""
    import replay

    assert not hasattr(replay, "record_study")
    offenders = [
        f"{p.relative_to(REPO)}: {name}"
        for p in (REPO / "replay").rglob("*.py")
        for name in _imports(p)
        if name.endswith(".record_study") or (name.endswith(".run_trial") and p.name != "verify.py")
    ]
    assert not offenders


def test_one_error_root():
    from analyze.errors import AnalyzeError
    from policies.errors import GroundhogError, PolicyError
    from record.errors import RecordError
    from replay.errors import ReplayError

    for cls in (AnalyzeError, PolicyError, RecordError, ReplayError):
        assert issubclass(cls, GroundhogError)


@pytest.mark.slow
def test_types_check():
    mypy = pytest.importorskip("mypy.api")
    out, err, status = mypy.run(["--config-file", str(REPO / "pyproject.toml"), "--no-error-summary"])
    assert status == 0, out + err


def _ruff(*args: str) -> subprocess.CompletedProcess:
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    return subprocess.run([ruff, *args], capture_output=True, text=True, check=False, cwd=REPO)


def test_ruff_is_clean():
    """Lint rules, complexity (C901 ≤ 25) and parameters (≤ 12) as pyproject.toml sets them."""
    result = _ruff("check", "--quiet", str(REPO))
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_formatter_formats():
    """``ruff format`` leaves every file as it is; it is switched off for at most 20 lines."""
    result = _ruff("format", "--check", "--quiet", str(REPO))
    assert result.returncode == 0, result.stdout + result.stderr
    skips = sum(p.read_text(encoding="utf-8").count("fmt: skip") for p in _modules())
    assert skips <= 20
