"""Labels from a study file are inert in every report format: no HTML or link survives in Markdown,
every LaTeX special character prints as itself."""

from __future__ import annotations

import re
import shutil

from hypothesis import given
from hypothesis import strategies as st

from analyze.escaping import latex_text, markdown_text
from analyze.report import label_latex
from analyze.study import analyze_study
from record.config import load_study
from tests.conftest import STUDIES

_UNLATEX = {
    r"\textbackslash{}": "\\",
    r"\textasciitilde{}": "~",
    r"\textasciicircum{}": "^",
    r"\textless{}": "<",
    r"\textgreater{}": ">",
    r"\&": "&",
    r"\%": "%",
    r"\$": "$",
    r"\#": "#",
    r"\_": "_",
    r"\{": "{",
    r"\}": "}",
}
_UNLATEX_RE = re.compile("|".join(re.escape(k) for k in sorted(_UNLATEX, key=len, reverse=True)))
_TEXT = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\r\n"))


@given(_TEXT)
def test_latex_escaping_round_trips(text):
    escaped = latex_text(text)
    assert _UNLATEX_RE.sub(lambda m: _UNLATEX[m.group()], escaped) == text
    # no special character is left bare
    bare = _UNLATEX_RE.sub("", escaped)
    assert not set(bare) & set("\\&%$#_{}~^<>")


@given(_TEXT)
def test_markdown_escaping_round_trips_and_leaves_nothing_active(text):
    escaped = markdown_text(text)
    assert re.sub(r"\\(.)", r"\1", escaped) == text  # CommonMark shows an escaped character as itself
    assert not re.search(r"(?<!\\)(?:\\\\)*[<>|\[\]`*_&~!]", escaped)


def test_a_hostile_label_is_inert_in_every_report(tmp_path, recorded_fsm_vs_mdp):
    hostile = "<script>alert(1)</script> [x](javascript:alert(1)) | 50% T0^t_{1} \\\\ & ~"
    text = (STUDIES / "single-fsm-vs-mdp.toml").read_text().replace('label = "MDP"', f"label = '{hostile}'")
    path = tmp_path / "single-fsm-vs-mdp.toml"
    path.write_text(text)
    study = load_study(path)
    shutil.copytree(recorded_fsm_vs_mdp / study.name, tmp_path / "out" / study.name)
    result = analyze_study(study, out=tmp_path / "out", trials=40, figures=False, report=True)
    for name in ("percent_change.md", "statistics.md"):
        md = (result.reports / name).read_text()
        assert not re.search(r"(?<!\\)<script", md) and not re.search(r"(?<!\\)\]\(javascript", md)
        assert "\\<script\\>" in md
    html = (result.reports / "report.html").read_text()
    assert "<script>alert" not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    tex = (result.reports / "report.tex").read_text()
    assert label_latex(hostile) in tex and r"\textbackslash\{\}" not in tex
    assert r"T0\textsuperscript{t}" in tex
