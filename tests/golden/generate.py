"""Record the golden episodes and write their sha256 to ``hashes.json`` (see README.md here).

Run with the code whose episodes are the reference, e.g. a checkout of the commit named in
README.md::

    PYTHONPATH=/path/to/that/checkout python tests/golden/generate.py --out /tmp/golden

Only the public API is used (both the one entry point of today and, before issue 22, replay's),
so the script runs unchanged on the code before and after a change of the trial loop.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path

from record import load_study, resolve_study

try:  # one entry point, run options in one record
    from record.run import RunOptions, record_study

    def _record(study, out, trials, seed, workers, foxglove):
        run = RunOptions(workers=workers, progress=False)
        record_study(study, out=out, trials=trials, seed=seed, foxglove=foxglove, run=run)

except ImportError:  # the code before issue 22: Groundhog Day recorded through replay, options as keywords
    from replay import record_study

    def _record(study, out, trials, seed, workers, foxglove):
        record_study(study, out=out, trials=trials, seed=seed, workers=workers, progress=False, foxglove=foxglove)


HERE = Path(__file__).resolve().parent

#: (study, seeds and trials per arm, foxglove). The first seed of each entry is the study's own.
SETS: list[tuple[str, list[tuple[int | None, int]], bool]] = [
    *[
        (name, [(None, 10), (1, 2), (2, 2)], False)
        for name in (
            "swarm-both-ambiguities",
            "swarm-theta-g-only",
            "swarm-map-d",
            "swarm-time-varying",
            "swarm-agent-count",
            "swarm-perception-range",
            "swarm-perception-range-map-d",
            "diverse-swarm",
            "diverse-swarm-map-d",
            "diverse-time-varying",
            "diverse-time-varying-map-d",
            "gd-individual",
            "gd-recursive",
            "gd-map-d",
            "gd-individual-k",
            "gd-recursive-k",
            "air-hockey-sim",
        )
    ],
    (str(HERE / "swarm-options.toml"), [(None, 10), (8, 3), (9, 3)], False),
    ("swarm-both-ambiguities", [(None, 2)], True),
    ("gd-individual", [(None, 2)], True),
    ("single-fsm-vs-mdp", [(None, 5), (1, 2)], False),
    ("single-mmmdp-voting", [(None, 5), (1, 2)], False),
    ("traffic-mm-pomdp", [(None, 2)], False),
]


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="scratch directory for the episodes")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", nargs="+", metavar="STUDY", help="regenerate only these sets, keep the others")
    args = parser.parse_args()
    entries = []
    for name, runs, foxglove in SETS:
        if args.only and Path(name).name not in args.only:
            continue
        study = load_study(resolve_study(name))
        for seed, trials in runs:
            seed_value = study.seed if seed is None else seed
            root = args.out / f"{study.name}-seed{seed_value}{'-fox' if foxglove else ''}"
            started = time.perf_counter()
            _record(study, root, trials, seed_value, args.workers, foxglove)
            files = {
                str(p.relative_to(root / study.name)): sha256(p) for p in sorted((root / study.name).rglob("*.mcap"))
            }
            entries.append(
                {
                    "study": name if "/" not in name else Path(name).name,
                    "seed": seed_value,
                    "trials": trials,
                    "foxglove": foxglove,
                    "files": files,
                }
            )
            print(
                f"{study.name} seed {seed_value}: {len(files)} episodes in {time.perf_counter() - started:.1f} s",
                flush=True,
            )
    if args.only:  # the new entries take the place of the old ones of their studies
        old, fresh, entries = json.loads((HERE / "hashes.json").read_text(encoding="utf-8")), entries, []
        for e in old:
            if e["study"] not in args.only:
                entries.append(e)
            elif fresh:
                entries += [f for f in fresh if f["study"] == e["study"]]
                fresh = [f for f in fresh if f["study"] != e["study"]]
        entries += fresh
    (HERE / "hashes.json").write_text(json.dumps(entries, indent=0, sort_keys=True) + "\n", encoding="utf-8")
    print(f"{sum(len(e['files']) for e in entries)} hashes → {HERE / 'hashes.json'}")


if __name__ == "__main__":
    main()
