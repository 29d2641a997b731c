"""Where Groundhog runs SQL: user-written filters in a sandbox, its own queries deterministically.

A filter such as ``datasets ls --where "arm = 'mdp-T2' AND U_total < 0"`` is the user's string,
and so is a filter in a script that lists a dataset somebody sent. It must not become a second
statement, read a file or change DuckDB's settings. Two fences:

* :func:`where_expression` accepts exactly one SQL expression — DuckDB's own expression parser
  decides (``1=1; COPY …`` and ``… UNION ALL SELECT …`` are not one expression) — with no
  sub-query (no ``SELECT`` anywhere) and naming only the columns of the table it filters;
* :func:`sandbox` is a fresh in-memory DuckDB connection with file system and network access
  switched off and its configuration locked, holding only the tables handed to it as Arrow data.

Either fence alone stops the known attacks; both hold for the ones nobody has thought of yet.

Groundhog's own queries over the tables it wrote (the statistics, the specialization table) run on
:func:`local_connection`: one thread, so every aggregate adds its rows in the same order and the
same episodes give the same statistics to the last digit, run after run.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import pyarrow as pa

from policies.errors import parameter

from .errors import AnalyzeError

if TYPE_CHECKING:
    import duckdb

__all__ = ["FILTER_FUNCTIONS", "local_connection", "run_bounded", "sandbox", "where_expression"]

#: Words that only a statement or a sub-query needs.
_STATEMENT_WORDS = frozenset(
    [
        "select",
        "from",
        "union",
        "intersect",
        "except",
        "copy",
        "attach",
        "detach",
        "pragma",
        "set",
        "reset",
        "install",
        "load",
        "call",
        "export",
        "import",
        "create",
        "drop",
        "alter",
        "insert",
        "update",
        "delete",
        "with",
        "values",
        "table",
        "describe",
        "summarize",
        "checkpoint",
        "vacuum",
        "use",
        "begin",
        "commit",
        "rollback",
    ]
)


#: The functions a filter may call: arithmetic, text and list tests whose result is no larger than
#: their arguments. Others — ``repeat`` (gigabytes from a few bytes), ``current_setting`` (the
#: user's settings), and everything that reads or writes — are refused by name.
FILTER_FUNCTIONS = frozenset(
    [
        "abs", "ceil", "ceiling", "floor", "round", "trunc", "sign", "sqrt", "cbrt", "exp", "ln", "log",
        "log10", "log2", "pow", "power", "mod", "greatest", "least", "isnan", "isinf", "isfinite",
        "length", "strlen", "len", "lower", "upper", "lcase", "ucase", "trim", "ltrim", "rtrim",
        "starts_with", "ends_with", "contains", "prefix", "suffix", "strpos", "instr", "substring",
        "substr", "left", "right", "reverse", "split_part", "regexp_matches", "regexp_full_match",
        "regexp_extract", "ifnull", "nullif", "list_contains", "list_has", "array_contains",
    ]
)  # fmt: skip

#: Seconds a filter may run before it is stopped.
FILTER_SECONDS = 30.0


def run_bounded(
    con: duckdb.DuckDBPyConnection, query: str, *, seconds: float = FILTER_SECONDS
) -> tuple[list[str], list[tuple]]:
    """Run ``query`` on ``con`` to the end — its columns and rows — interrupted after ``seconds``.

    Raises:
        AnalyzeError: the query ran past the limit.
    """
    import threading

    import duckdb

    timer = threading.Timer(seconds, con.interrupt)
    timer.start()
    try:
        rel = con.sql(query)
        assert rel is not None  # a SELECT always gives a relation
        return list(rel.columns), rel.fetchall()
    except duckdb.InterruptException:
        raise AnalyzeError(f"the filter ran for more than {seconds:g} s and was stopped") from None
    finally:
        timer.cancel()


def local_connection() -> duckdb.DuckDBPyConnection:
    """An in-memory connection for Groundhog's own queries over its own tables: one thread, so
    results do not depend on how the work was split."""
    import duckdb

    return duckdb.connect(":memory:", config={"threads": 1})


def sandbox(tables: dict[str, pa.Table]) -> duckdb.DuckDBPyConnection:
    """An in-memory connection holding ``tables`` (registered by name), that can read nothing else."""
    import duckdb

    con = duckdb.connect(
        ":memory:",
        config={
            "enable_external_access": False,
            "autoinstall_known_extensions": False,
            "autoload_known_extensions": False,
            "threads": 1,
            "memory_limit": "512MB",
            "max_expression_depth": 200,
        },
    )
    for name, table in tables.items():
        con.register(name, table)
    con.execute("SET lock_configuration = true")
    return con


def where_expression(text: str, columns: Iterable[str], *, option: str = "where") -> str:
    """``text`` checked to be one SQL expression over ``columns`` (returned as given).

    Raises:
        AnalyzeError: naming the parameter ``option`` and the value: not one expression, a sub-query or statement
            word, or a name that is not a column.
    """
    import duckdb

    names = {c.lower() for c in columns}
    known = ", ".join(columns)
    option = parameter(option)
    if "\x00" in text:
        raise AnalyzeError(f"{option} {text!r}: holds a NUL character")
    try:
        duckdb.SQLExpression(text)
    except duckdb.Error as exc:
        detail = " ".join(str(exc).split())
        raise AnalyzeError(f"{option} {text!r}: not one SQL expression over the columns ({known}): {detail}") from None
    try:
        tokens = duckdb.tokenize(text)
    except duckdb.Error as exc:  # pragma: no cover - the parser above accepted it
        raise AnalyzeError(f"{option} {text!r}: {exc}") from None
    ends = [start for start, _kind in tokens[1:]] + [len(text)]
    for (start, kind), end in zip(tokens, ends, strict=True):
        word = text[start:end].strip()
        if kind == duckdb.token_type.keyword and word.lower() in _STATEMENT_WORDS:
            raise AnalyzeError(
                f"{option} {text!r}: {word!r} has no place in a filter: one expression over the "
                f"columns ({known}), no statement or sub-query"
            )
        if kind == duckdb.token_type.identifier:
            name = word.strip('"').lower()
            after = text[end:].lstrip()
            if after.startswith("("):
                if name not in FILTER_FUNCTIONS:
                    raise AnalyzeError(
                        f"{option} {text!r}: function {word!r} is not one a filter may call "
                        f"({', '.join(sorted(FILTER_FUNCTIONS))})"
                    )
            elif name not in names:
                raise AnalyzeError(f"{option} {text!r}: no column {word!r} (columns: {known})")
    return text
