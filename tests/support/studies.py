"""Small variants of the bundled studies, quick to record."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import STUDIES


def small_study(tmp_path: Path) -> Path:
    """The bundled study at c_max = 2 with quick solver settings (policies solve in about a second)."""
    text = (STUDIES / "traffic-mm-pomdp.toml").read_text()
    text = text.replace("c_max = 5", "c_max = 2")
    for kind in ('kind = "pomdp",', 'kind = "mm-pomdp",'):
        text = text.replace(kind, kind + " beliefs = 300, tolerance = 1e-4,")
    path = tmp_path / "traffic-small.toml"
    path.write_text(text)
    return path
