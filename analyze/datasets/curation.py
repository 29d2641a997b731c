"""Dataset curation: seeded splits and safe merges of episode trees (``groundhog datasets split/merge``).

Both work from the catalog (:mod:`analyze.datasets.catalog`) and never move or delete an episode:

* :func:`split` assigns every valid episode of a root to a part (``train``/``test`` or any names)
  by trial index (every arm's trial k lands in the same part — paired comparisons stay paired), by
  episode or by arm, with a seeded permutation of the keys cut at the given ratios. The
  assignment is written to ``ROOT/.groundhog/splits/<name>.parquet`` (path, episode id, part,
  seed, ratios) — ``datasets ls`` shows the part as a column — and, with ``out``, each part is
  materialised as hard links (copies across file systems) under ``OUT/<part>/``;
* :func:`merge` combines two roots into a new one (links again): an episode id present in both
  with different bytes, or episodes of different format versions, stop the merge before anything
  is written; identical duplicates are kept once.

An existing split of the same name, or an existing target directory, is only replaced with
``force``.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from policies.errors import parameter
from record.episode import confined_dir, derived_dir, is_link, safe_component, split_path
from record.replacing import replacing

from ..errors import AnalyzeError
from .catalog import kept_in, refresh

__all__ = ["MergeResult", "merge", "split"]


def _catalog_rows(root: Path, progress: bool = False) -> list[dict]:
    info = refresh(root, progress=progress)
    return pq.read_table(info.path).to_pylist()


def _link(src: Path, dst: Path, out: Path) -> None:
    """``dst`` (under ``out``) as a hard link to ``src`` (a copy across file systems), replacing what
    was there; no folder on the way may be a link (:func:`record.episode.confined_dir`)."""
    confined_dir(out, dst.parent)
    if is_link(dst):
        dst.unlink()  # a link a dataset brought: removed, never written through
    if dst.exists() and dst.samefile(src):
        return
    dst.unlink(missing_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _outside(out: Path, *roots: Path) -> None:
    """Refuse an ``out`` inside one of ``roots`` (its links would become episodes of that root) or
    one holding a root."""
    o = out.resolve()
    for root in roots:
        r = root.resolve()
        if o == r or r in o.parents or o in r.parents:
            raise AnalyzeError(f"{parameter('out')} {out} overlaps the dataset root {root}: choose a folder outside it")


def split(
    root: Path,
    *,
    ratios: list[float],
    seed: int,
    by: str = "trial",
    names: list[str] | None = None,
    name: str = "split",
    out: Path | None = None,
    force: bool = False,
) -> dict[str, int]:
    """Assign the valid episodes under ``root`` to parts; returns the number of episodes per part."""
    root = Path(root)
    if by not in ("trial", "episode", "arm"):
        raise AnalyzeError(f"{parameter('by')} must be trial, episode or arm, got {by!r}")
    if not ratios or any(r <= 0 for r in ratios) or abs(sum(ratios) - 1.0) > 1e-9:
        raise AnalyzeError(f"{parameter('ratios')} must be positive and sum to 1, got {ratios}")
    names = names or (["train", "test"] if len(ratios) == 2 else [f"part{k}" for k in range(len(ratios))])
    if len(names) != len(ratios):
        raise AnalyzeError(f"{len(names)} part names for {len(ratios)} ratios")
    if len(set(names)) != len(names):
        raise AnalyzeError(f"part names repeat: {names}")
    for part in names:
        safe_component(part, "part name")  # each part is a folder under --out
    if out is not None:
        _outside(Path(out), root)
    meta, elsewhere = kept_in(root)
    target = split_path(root, name, meta=meta if elsewhere else None)
    if target.exists() and not force:
        raise AnalyzeError(
            f"split {name!r} exists ({target}); use {parameter('force')} to replace it or choose another "
            f"{parameter('name')}"
        )
    if out is not None and Path(out).exists() and any(Path(out).iterdir()) and not force:
        raise AnalyzeError(f"{out} exists and is not empty; use {parameter('force')} or another {parameter('out')}")
    rows = [r for r in _catalog_rows(root) if r["status"] == "ok"]
    if not rows:
        raise AnalyzeError(f"{root}: no valid episode to split")
    key = {
        "trial": lambda r: (r["study"], r["trial"]),
        "episode": lambda r: r["episode_id"],
        "arm": lambda r: (r["study"], r["arm"]),
    }[by]
    keys = sorted({key(r) for r in rows}, key=str)
    order = np.random.default_rng(seed).permutation(len(keys))
    cuts = np.floor(np.cumsum(ratios) * len(keys) + 1e-9).astype(int)
    part_of = {}
    for rank, k in enumerate(order):
        part_of[keys[k]] = names[int(np.searchsorted(cuts, rank, side="right"))]
    table = pa.table(
        {
            "path": [r["path"] for r in rows],
            "episode_id": [r["episode_id"] for r in rows],
            "part": [part_of[key(r)] for r in rows],
            "by": [by] * len(rows),
            "seed": [seed] * len(rows),
            "ratios": [",".join(str(x) for x in ratios)] * len(rows),
        }
    )
    if not elsewhere:
        derived_dir(root, target.parent)  # ROOT/.groundhog/splits: a real folder, no links in it
    target.parent.mkdir(parents=True, exist_ok=True)
    with replacing(target) as tmp:
        pq.write_table(table, tmp)
    if out is not None:
        for r in rows:
            _link(root / r["path"], Path(out) / part_of[key(r)] / r["path"], Path(out))
    counts: dict[str, int] = dict.fromkeys(names, 0)
    for r in rows:
        counts[part_of[key(r)]] += 1
    return counts


@dataclass(frozen=True)
class MergeResult:
    """Episodes linked into the merged root, and identical duplicates kept once."""

    out: Path
    linked: int
    duplicates: int


def merge(a: Path, b: Path, *, out: Path, force: bool = False, progress: bool = False) -> MergeResult:
    """Combine the valid episodes of roots ``a`` and ``b`` into ``out`` (hard links; nothing moved;
    ``progress``: bars on stderr while the catalogs are brought up to date and the files linked).

    Raises:
        AnalyzeError: ``out`` exists (without ``force``), an episode id is in both with different
            content, or the roots mix episode format versions.
    """
    out = Path(out)
    _outside(out, Path(a), Path(b))
    if out.exists() and any(out.iterdir()) and not force:
        raise AnalyzeError(f"{out} exists and is not empty; use {parameter('force')} or another {parameter('out')}")
    sources = [(Path(a), _catalog_rows(Path(a), progress)), (Path(b), _catalog_rows(Path(b), progress))]
    by_id: dict[str, tuple[Path, dict]] = {}
    plan: list[tuple[Path, str]] = []
    duplicates = 0
    for root, rows in sources:
        for r in rows:
            if r["status"] != "ok":
                continue
            seen = by_id.get(r["episode_id"])
            if seen is not None:
                if seen[1]["sha256"] != r["sha256"]:
                    raise AnalyzeError(
                        f"episode {r['episode_id']} is in both roots with different content: "
                        f"{seen[0] / seen[1]['path']} and {root / r['path']}"
                    )
                duplicates += 1
                continue
            if r["path"] in {p for _root, p in plan}:
                raise AnalyzeError(f"{r['path']} names different episodes in {a} and {b}")
            by_id[r["episode_id"]] = (root, r)
            plan.append((root, r["path"]))
    formats = _formats(sources)
    if len(formats) > 1:
        raise AnalyzeError(f"the roots hold episodes of different format versions: {sorted(formats)}")
    from tqdm import tqdm

    shown = progress and len(plan) > 200
    for root, rel in tqdm(plan, desc="merge: linking", unit="episode", disable=not shown or None, leave=False):
        _link(root / rel, out / rel, out)
    refresh(out, progress=progress)
    return MergeResult(out, len(plan), duplicates)


def _formats(sources: list[tuple[Path, list[dict]]]) -> set[str]:
    from record.episode import read_episode

    found = set()
    for root, rows in sources:
        for r in rows:
            if r["status"] == "ok":
                found.add(read_episode(root / r["path"]).info.format)
                break  # the catalog only holds episodes this reader accepts: one per root tells the version
    return found
