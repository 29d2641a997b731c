"""Text from a study file or a dataset, made inert in the formats reports are written in.

Labels, titles and descriptions come from study files, which may come from elsewhere: in a
Markdown report a label such as ``<img src=x onerror=…>`` or ``[x](javascript:…)`` must show as
the characters it is, and a ``|`` must not split a table cell; in LaTeX every special character
must print as itself. (HTML reports use :func:`html.escape`.)
"""

from __future__ import annotations

__all__ = ["latex_text", "markdown_text"]

#: What can start HTML, an entity, a link or image, emphasis, code, strike-through or a table cell.
_MARKDOWN = {ord(c): "\\" + c for c in "\\`*_[]<>|&~!"}
_MARKDOWN.update({ord("\n"): " ", ord("\r"): " "})

_LATEX = {
    ord("\\"): r"\textbackslash{}",
    ord("&"): r"\&",
    ord("%"): r"\%",
    ord("$"): r"\$",
    ord("#"): r"\#",
    ord("_"): r"\_",
    ord("{"): r"\{",
    ord("}"): r"\}",
    ord("~"): r"\textasciitilde{}",
    ord("^"): r"\textasciicircum{}",
    ord("<"): r"\textless{}",
    ord(">"): r"\textgreater{}",
    ord("\n"): " ",
    ord("\r"): " ",
}


def markdown_text(text: str) -> str:
    """``text`` as literal CommonMark inline text: each character that could begin HTML, an entity,
    a link, emphasis, code or a table cell backslash-escaped (CommonMark shows an escaped punctuation
    character as itself), and line breaks as spaces; the rest (``T0^t``, ``(a)``) is left readable."""
    return text.translate(_MARKDOWN)


def latex_text(text: str) -> str:
    """``text`` as literal LaTeX text, in one pass (so the braces an escape adds are not escaped again)."""
    return text.translate(_LATEX)
