"""How the multi-model traffic controller's vote behaved (dissertation Appendix A, Figure A.2.1).

The dissertation reads its figure as: majority voting (MV) does poorly under the "normal" model,
because the decision-makers with wrong models out-vote the one with the right model, while weighted
majority voting (WMV) behaves like the single POMDP of the true model, because the belief of the
uncertainty model (BUM) converges on the true model. Both halves of that reading can be checked on
the recorded episodes: every multi-model trial records, per step, each decision-maker's vote, the
BUM weights the vote used and the action chosen (topic ``/arbitration``).

For every multi-model arm whose true (T, O) pair is one of its decision-makers' own:

* the BUM weight of the true pair at every step, averaged over trials (the figure);
* how often the action chosen is the true pair's decision-maker's vote — overall, and on the steps
  where the BUM already puts at least half its weight on the true pair;
* in how many trials the BUM ever puts ≥ 0.5 on the true pair, and the median first step it does;
* in how many trials the true pair leads the BUM at the last step.

Arms whose true model none of the decision-makers knows (T4, road work) have no matching
decision-maker and are left out.
"""

from __future__ import annotations

import csv
from collections.abc import Collection, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from record.episode import StudyLayout, read_episode
from record.errors import EpisodeError
from record.workers import worker_context

from .escaping import markdown_text
from .plots import _save, plot_label, plt

__all__ = ["VoteSummary", "trial_vote", "vote_html", "vote_summary", "write_vote_analysis"]

#: The BUM weight at which the true pair is taken to lead the vote.
HALF = 0.5


@dataclass
class VoteSummary:
    """The vote of one multi-model arm over its trials (see the module doc)."""

    arm: str
    method: str
    true_pair: str
    trials: int
    steps: int
    #: Mean BUM weight of the true pair at each step (the weight the step's vote used).
    weight: np.ndarray
    agreement: float
    agreement_after: float | None
    reached: int
    median_first: float | None
    leads_at_end: int

    @property
    def reached_share(self) -> float:
        return self.reached / self.trials if self.trials else float("nan")


class _Vote(msgspec.Struct, frozen=True, gc=False):
    """The fields of an ``/arbitration`` message (:class:`record.episode.ArbitrationMsg`) the vote
    analysis reads; the others are passed over unread. Only episodes the conversion accepted are
    read this way — checked in full, or written by this user's ``record`` — so the strict type has
    already held for every field."""

    models: list[str]
    votes: list[int]
    weights: list[float]
    chosen: int


_VOTES = msgspec.json.Decoder(list[_Vote])


def trial_vote(path: Path, true_pair: str) -> tuple[np.ndarray, np.ndarray, bool] | None:
    """One episode: the true pair's BUM weight per step, whether each step chose its vote, and
    whether it leads the BUM at the end — or None when no decision-maker has that pair."""
    payloads = read_episode(path, topics=("/arbitration",), compiled=True).payloads("/arbitration")
    try:
        steps = _VOTES.decode(b"[" + b",".join(payloads) + b"]")
    except msgspec.DecodeError as exc:  # not what the conversion accepted: the file changed since
        raise EpisodeError(path, f"an /arbitration message does not decode: {exc}", topic="/arbitration") from None
    if not steps or true_pair not in steps[0].models:
        return None
    j = steps[0].models.index(true_pair)
    weight = np.array([m.weights[j] for m in steps])
    agree = np.array([m.chosen == m.votes[j] for m in steps])
    last = steps[-1].weights
    return weight, agree, bool(np.argmax(last) == j)


def _arm_votes(files: list[str], true_pair: str) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    out = []
    for f in files:
        try:
            got = trial_vote(Path(f), true_pair)
        except EpisodeError:  # the file changed since the conversion accepted it: left out, as it would be
            continue
        if got is not None:
            out.append(got)
    return out


def vote_summary(
    layout: StudyLayout,
    arms: Sequence[tuple[str, str, str]],
    *,
    trials: int,
    workers: int | None = None,
    invalid: Mapping[str, Collection[str]] | None = None,
) -> list[VoteSummary]:
    """Summaries of ``arms`` — ``(arm name, method, true pair)`` — over trials ``0 … trials − 1``.

    ``invalid``: per arm, the names of the files the conversion found invalid (:class:`ArmExport`'s
    ``invalid``): left out, so the vote rests on the same episodes as the statistics. Call it after
    the conversion: the other files are read as the episodes it accepted."""
    from record.episode import trial_of_file

    jobs: list[tuple[int, list[str], str]] = []
    for index, (arm, _method, pair) in enumerate(arms):
        folder = layout.arm_dir(arm)
        refused = set((invalid or {}).get(arm, ()))
        files = sorted(
            str(p) for p in folder.glob("*.mcap") if (trial_of_file(p.name) or 0) < trials and p.name not in refused
        )
        for start in range(0, len(files), 100):
            jobs.append((index, files[start : start + 100], pair))
    results: list[list[tuple[np.ndarray, np.ndarray, bool]]] = [[] for _ in arms]
    if workers == 1 or len(jobs) < 2:
        parts = [_arm_votes(files, pair) for _i, files, pair in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=worker_context()) as pool:
            parts = list(pool.map(_arm_votes, [j[1] for j in jobs], [j[2] for j in jobs]))
    for (index, _files, _pair), part in zip(jobs, parts, strict=True):
        results[index].extend(part)
    summaries = []
    for (arm, method, pair), runs in zip(arms, results, strict=True):
        if not runs:
            continue
        n = min(len(w) for w, _a, _l in runs)
        weights = np.stack([w[:n] for w, _a, _l in runs])
        agree = np.stack([a[:n] for _w, a, _l in runs])
        held = weights >= HALF
        first = [int(np.argmax(h)) for h in held if h.any()]
        summaries.append(
            VoteSummary(
                arm=arm,
                method=method,
                true_pair=pair,
                trials=len(runs),
                steps=n,
                weight=weights.mean(axis=0),
                agreement=float(agree.mean()),
                agreement_after=float(agree[held].mean()) if held.any() else None,
                reached=len(first),
                median_first=float(np.median(first)) if first else None,
                leads_at_end=sum(lead for _w, _a, lead in runs),
            )
        )
    return summaries


def vote_plot(summaries: Sequence[VoteSummary], *, path_stem: Path) -> list[Path]:
    """The true pair's mean BUM weight over the steps, one panel per arbitration method."""
    methods = list(dict.fromkeys(s.method for s in summaries))
    with plt.rc_context({"font.size": 11}):
        fig, axes = plt.subplots(1, len(methods), figsize=(6.0 * len(methods), 4.2), squeeze=False, sharey=True)
        for ax, method in zip(axes[0], methods, strict=True):
            for s in (s for s in summaries if s.method == method):
                ax.plot(np.arange(s.steps), s.weight, label=plot_label(s.true_pair), lw=1.4)
            ax.axhline(HALF, color="0.5", lw=0.8, ls=":")
            ax.set_title(method.upper())
            ax.set_xlabel("Step")
            ax.set_ylim(0, 1)
            ax.grid(True, alpha=0.4)
        axes[0][0].set_ylabel("BUM weight of the true model (mean over trials)")
        axes[0][-1].legend(title="True model", fontsize=9, loc="center left", bbox_to_anchor=(1.02, 0.5))
        fig.suptitle("Does the belief of the uncertainty model find the true model?", y=1.02)
        return _save(fig, path_stem)


def _cell(value: float | None, fmt: str) -> str:
    return "—" if value is None else format(value, fmt)


def write_vote_analysis(summaries: Sequence[VoteSummary], *, labels: dict[str, str], layout: StudyLayout) -> list[Path]:
    """``traffic_vote.md``, ``traffic_vote.csv`` and the figure ``traffic_bum``."""
    md = [
        "# The multi-model vote",
        "",
        "For each multi-model arm whose true model is one of its decision-makers' own: how often the action "
        "chosen was that decision-maker's vote (over all steps, and over the steps where the belief of the "
        "uncertainty model already gave the true model at least 0.5), in how many trials the BUM ever gave "
        "the true model ≥ 0.5 and from which step (median), and in how many it led at the last step.",
        "",
        "| Arm | Trials | Chose the true model's vote | … once BUM ≥ 0.5 | BUM ≥ 0.5 reached | Median first step "
        "| True model leads at the end | Mean BUM weight, last step |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        md.append(
            f"| {markdown_text(labels.get(s.arm, s.arm))} | {s.trials} | {s.agreement:.1%} | "
            f"{_cell(s.agreement_after, '.1%')} | {s.reached}/{s.trials} | {_cell(s.median_first, '.0f')} | "
            f"{s.leads_at_end}/{s.trials} | {s.weight[-1]:.3f} |"
        )
    reports = layout.reports
    md_path = reports / "traffic_vote.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
    csv_path = reports / "traffic_vote.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(
            [
                "arm",
                "method",
                "true_model",
                "trials",
                "agreement",
                "agreement_once_half",
                "reached_half",
                "median_first_step_half",
                "leads_at_end",
                "mean_weight_last_step",
            ]
        )
        for s in summaries:
            w.writerow(
                [
                    s.arm,
                    s.method,
                    s.true_pair,
                    s.trials,
                    repr(s.agreement),
                    "" if s.agreement_after is None else repr(s.agreement_after),
                    s.reached,
                    "" if s.median_first is None else repr(s.median_first),
                    s.leads_at_end,
                    repr(float(s.weight[-1])),
                ]
            )
    return [md_path, csv_path, *vote_plot(summaries, path_stem=layout.figures / "traffic_bum")]


def vote_html(summaries: Sequence[VoteSummary], *, labels: dict[str, str], figure: Path | None) -> str:
    """The report's section on the vote: the table of :func:`write_vote_analysis` and the figure."""
    import base64
    import html

    head = (
        "<table><tr><th>Arm</th><th>Trials</th><th>Chose the true model's vote</th><th>… once BUM ≥ 0.5</th>"
        "<th>BUM ≥ 0.5 reached</th><th>Median first step</th><th>True model leads at the end</th>"
        "</tr>"
    )
    rows = "".join(
        f"<tr><td>{html.escape(labels.get(s.arm, s.arm))}</td><td>{s.trials}</td><td>{s.agreement:.1%}</td>"
        f"<td>{_cell(s.agreement_after, '.1%')}</td><td>{s.reached}/{s.trials}</td>"
        f"<td>{_cell(s.median_first, '.0f')}</td><td>{s.leads_at_end}/{s.trials}</td></tr>"
        for s in summaries
    )
    img = ""
    if figure is not None and figure.exists():
        data = base64.b64encode(figure.read_bytes()).decode()
        img = (
            f"<figure><img style='max-width:100%' alt='BUM weight of the true model over the steps' "
            f"src='data:image/png;base64,{data}'><figcaption>Mean BUM weight of the true model at each step, "
            "per true model, for MV and WMV.</figcaption></figure>"
        )
    return (
        "<h2>The multi-model vote</h2><p>How often the multi-model controller played the vote of the "
        "decision-maker whose model is the true one, and whether the belief of the uncertainty model (BUM) "
        "found that model. With two actions, a model holding more than half the weight decides a weighted "
        "vote; before the BUM gets there, WMV is a majority vote with unequal weights.</p>"
        + head
        + rows
        + "</table>"
        + img
    )
