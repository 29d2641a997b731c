"""Emergent specialisation of diverse swarms (dissertation §4.15–4.16).

In a diverse swarm robots of different personalities (hidden headings) can grab different food
clusters, and listen only to robots of their own personality. The expected emergent behaviour is
that each personality focuses on the cluster it can pick up. This module counts, per arm and
personality, the food delivered from each cluster (the quadrant the food came from) per robot and
trial, and draws it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from record.episode import StudyLayout

from .escaping import markdown_text
from .plots import _save, plt

__all__ = ["specialization_plot", "specialization_table", "write_specialization"]

_QUERY = """
WITH robots AS (
    SELECT arm, personality, count(*) AS robot_trials
    FROM read_parquet({episodes}, hive_partitioning = true)
    WHERE personality IS NOT NULL AND trial < {trials}
    GROUP BY arm, personality
),
delivered AS (
    SELECT arm, personality, cluster, count(*) AS food
    FROM read_parquet({deliveries}, hive_partitioning = true)
    WHERE trial < {trials}
    GROUP BY arm, personality, cluster
)
SELECT d.arm, d.personality, d.cluster, d.food, r.robot_trials, d.food / r.robot_trials AS per_robot
FROM delivered d JOIN robots r USING (arm, personality)
ORDER BY d.arm, d.personality, d.cluster
"""


def specialization_table(
    layout: StudyLayout, arms: list[str], *, trials: int | None = None
) -> list[tuple[str, int, str, int, int, float]]:
    """Rows ``(arm, personality, cluster, food delivered, robot-trials, food per robot-trial)`` of
    the trials ``0 … trials − 1`` of ``arms`` (None: every trial)."""
    from .sql import local_connection

    con = local_connection()

    def files(table: str) -> str:
        return "[" + ", ".join("'" + str(layout.table_part(table, a)).replace("'", "''") + "'" for a in arms) + "]"

    limit = 2**62 if trials is None else int(trials)
    query = _QUERY.format(episodes=files("episodes"), deliveries=files("deliveries"), trials=limit)
    relation = con.sql(query)
    assert relation is not None  # a SELECT always gives a relation
    rows = relation.fetchall()
    con.close()
    wanted = set(arms)
    return [(a, int(p), c, int(f), int(n), float(x)) for a, p, c, f, n, x in rows if a in wanted and c is not None]


def specialization_plot(rows, *, labels: dict[str, str], path_stem: Path) -> list[Path]:
    """Grouped bars: one panel per arm, bars per personality, x = cluster."""
    arms = list(dict.fromkeys(r[0] for r in rows))
    clusters = sorted({r[2] for r in rows})
    personalities = sorted({r[1] for r in rows})
    with plt.rc_context({"font.size": 11}):
        fig, axes = plt.subplots(1, len(arms), figsize=(4.2 * len(arms) + 1, 4.0), squeeze=False, sharey=True)
        width = 0.8 / max(1, len(personalities))
        for ax, arm in zip(axes[0], arms, strict=True):
            for k, p in enumerate(personalities):
                values = [next((r[5] for r in rows if r[0] == arm and r[1] == p and r[2] == c), 0.0) for c in clusters]
                heading = ("E", "N", "W")[(p - 13) % 3] if 13 <= p <= 18 else "?"
                ax.bar(
                    np.arange(len(clusters)) + k * width, values, width, label=f"personality {p} (heading {heading})"
                )
            ax.set_xticks(np.arange(len(clusters)) + width * (len(personalities) - 1) / 2, clusters)
            ax.set_title(labels.get(arm, arm).replace(", ", "\n", 1), fontsize=9)
            ax.grid(True, axis="y", alpha=0.4)
        axes[0][0].set_ylabel("Food delivered per robot and trial")
        axes[0][-1].legend(fontsize=9)
        fig.suptitle("Food delivered by cluster of origin", y=1.02)
        return _save(fig, path_stem)


def write_specialization(rows, *, labels: dict[str, str], layout: StudyLayout) -> list[Path]:
    """``specialization.md``, ``specialization.csv`` and the figure."""
    md = [
        "# Specialisation: food delivered per personality and cluster",
        "",
        "Mean food delivered per robot and trial, by the quadrant the food came from.",
        "",
        "| Arm | Personality | Cluster | Food delivered | Robot-trials | Per robot-trial |",
        "|---|---:|---|---:|---:|---:|",
    ]
    for arm, p, c, food, n, per in rows:
        md.append(f"| {markdown_text(labels.get(arm, arm))} | {p} | {c} | {food} | {n} | {per:.3f} |")
    reports = layout.reports
    md_path = reports / "specialization.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
    csv_path = reports / "specialization.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["arm", "personality", "cluster", "food_delivered", "robot_trials", "per_robot_trial"])
        w.writerows([a, p, c, food, n, repr(per)] for a, p, c, food, n, per in rows)
    return [
        md_path,
        csv_path,
        *specialization_plot(rows, labels=labels, path_stem=layout.figures / "specialization"),
    ]
