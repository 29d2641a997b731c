"""Each study analysed in a background process while the next one records (``groundhog reproduce``).

A study's analysis — its episodes converted to Parquet, its statistics, figures and report — needs
nothing from the next study's recording, and run one after the other the two leave a core idle
for minutes: a recording compiles its trial loop and solves its policies in one process, an
analysis draws its figures and writes its report in one process. The lane runs the analyses in
the order they are submitted, one at a time, beside the recording, so the idle core is used.

Processes. The lane is forked once (:meth:`AnalysisLane.start`, before the caller records) and
forks one child per study; the child analyses the study, sends back what the index needs and
exits, so what a large study's analysis holds is given back before the next. polars's thread pool
is started in those children only, and that is the lane's one condition: a process forked from one
that had started the pool inherits the pool without its threads, and its first query hangs — so
the lane must be forked from a process that has run no polars query (the recording never does;
:func:`groundhog.reproduce.reproduce` overlaps only when polars is not even loaded).

Interrupts. The lane ignores Ctrl-C, and each child runs in a process group of its own with its
conversion workers, out of reach of the terminal's Ctrl-C. :meth:`AnalysisLane.close`, called by a
run that stops early, stops the lane at once (queued analyses are dropped), interrupts the child's
group and kills what is left of it after a grace period (a process pool can hang when Ctrl-C
reaches its workers mid-call). A lane whose caller is killed outright does the same and exits.

An analysis that fails in the lane is reported by the study's name and the error's text only; the
caller runs it again in its own process to raise the error itself (:func:`groundhog.reproduce.reproduce`
does), so a failure reads exactly as it would without the lane.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path

from record.config import Study, load_study
from record.workers import worker_context

__all__ = ["Analysed", "AnalysisLane"]


@dataclass
class Analysed:
    """What the index needs of one study's analysis: its wall time and the trials missing per arm,
    or the error that stopped it."""

    name: str
    seconds: float = 0.0
    missing: dict[str, int] = field(default_factory=dict)
    error: str | None = None


@dataclass(frozen=True)
class _Options:
    out: Path
    workers: int | None
    figures: bool
    report: bool
    training_sets: int | None


Analyse = Callable[..., object]


class AnalysisLane:
    """Studies analysed one at a time, in submission order, in a background process.

    ``analyse`` is called in the child as ``analyse(study, out=, trials=, workers=, figures=,
    report=)`` and returns an object with a ``missing`` mapping (:class:`analyze.study.StudyAnalysis`).
    """

    def __init__(
        self,
        analyse: Analyse,
        out: Path,
        *,
        workers: int | None = None,
        figures: bool = True,
        report: bool = True,
        training_sets: int | None = None,
    ) -> None:
        self._analyse = analyse
        self._options = _Options(Path(out), workers, figures, report, training_sets)
        self._process: BaseProcess | None = None
        self._conn: Connection | None = None
        #: Studies submitted and not yet reported, in order.
        self.pending: list[str] = []
        self._child: int | None = None

    def submit(self, study: Study, trials: int) -> None:
        """Queue ``study``'s analysis at ``trials`` per arm (the lane starts now if not yet started)."""
        if self._conn is None:
            self.start()
        assert self._conn is not None
        self._conn.send((str(study.path), study.name, trials))
        self.pending.append(study.name)

    def ready(self) -> list[Analysed]:
        """The analyses finished since the last call, without waiting."""
        out: list[Analysed] = []
        while self._conn is not None and self.pending and self._conn.poll():
            out += self._receive()
        return out

    def wait(self) -> list[Analysed]:
        """Wait for the next analysis to finish (nothing if none is pending)."""
        out: list[Analysed] = []
        while self._conn is not None and self.pending and not out:
            out += self._receive()
        return out

    def close(self) -> None:
        """Stop the lane. With analyses still pending (a run that stops early), the one in progress
        is stopped with its workers (:func:`_stop_group`) and the rest are dropped."""
        if self._conn is None:
            return
        if self.pending:
            with contextlib.suppress(OSError, EOFError):
                while self._conn.poll():  # a child started since the last look
                    self._receive()
        if self.pending and self._process is not None:
            self._process.terminate()  # the lane stops at once: no queued analysis starts
            if self._child is not None:
                _stop_group(self._child)
        else:
            with contextlib.suppress(OSError):  # the lane is gone already
                self._conn.send(None)
        self._conn.close()
        self._conn = None
        if self._process is not None:
            self._process.join(timeout=120)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join()
            self._process = None

    def start(self) -> None:
        """Fork the lane (see the module for when that is safe)."""
        ctx = worker_context()
        mine, theirs = ctx.Pipe()
        self._process = ctx.Process(
            target=_lane, args=(theirs, self._analyse, self._options), name="groundhog-analysis", daemon=False
        )
        self._process.start()
        theirs.close()
        self._conn = mine

    def _receive(self) -> list[Analysed]:
        assert self._conn is not None
        try:
            kind, payload = self._conn.recv()
        except EOFError:  # the lane itself died: every pending analysis is reported as failed
            failed = [Analysed(name, error="the analysis process ended unexpectedly") for name in self.pending]
            self.pending.clear()
            return failed
        if kind == "started":
            self._child = payload
            return []
        done = Analysed(**payload)
        self.pending.remove(done.name)
        self._child = None
        return [done]


def _lane(conn: Connection, analyse: Analyse, options: _Options) -> None:
    """The lane's loop: a child per submitted study, until told to stop or the caller is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    caller = os.getppid()
    importlib.import_module("analyze.study")  # loaded once (never used here), shared by every child
    from record.episode.compiled.step_columns import load_parser

    load_parser()  # the /step parser's machine code loaded once, shared by every child's workers
    ctx = worker_context()
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        path, name, trials = task
        results, sender = ctx.Pipe(duplex=False)
        child = ctx.Process(target=_analyse_one, args=(sender, analyse, options, path, name, trials))
        child.start()
        sender.close()
        conn.send(("started", child.pid))
        payload = _result(results, child, caller)
        child.join()
        results.close()
        if payload is None:
            payload = {"name": name, "error": f"the analysis process ended with exit code {child.exitcode}"}
        conn.send(("done", payload))


def _stop_group(pid: int, *, grace: float = 10.0) -> None:
    """Stop the analysis child ``pid`` and its conversion workers (its process group): interrupted
    first, as Ctrl-C would, so it cleans up; whatever is left after ``grace`` seconds (a pool can
    hang when Ctrl-C reaches its workers mid-call) is killed."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGINT)
        _wait_gone(pid, timeout=grace)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGKILL)
    _wait_gone(pid, timeout=grace)


def _wait_gone(pid: int, *, timeout: float) -> None:
    """Wait until process ``pid`` (not a child of this one) has exited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
        except (OSError, IndexError):
            return  # gone (or no /proc: nothing to wait on)
        if state in ("Z", "X"):
            return
        time.sleep(0.05)


def _result(results: Connection, child: BaseProcess, caller: int) -> dict | None:
    """The child's result, or None if it ended without one. If the caller is gone (killed: the lane
    is then another process's child), the child is stopped and so is the lane: nobody is waiting."""
    while not results.poll(1.0):
        if os.getppid() != caller:
            if child.pid is not None:
                _stop_group(child.pid)
            child.join()
            raise SystemExit(1)
    try:
        return results.recv()
    except EOFError:
        return None


def _analyse_one(sender: Connection, analyse: Analyse, options: _Options, path: str, name: str, trials: int) -> None:
    # A process group of its own, with its conversion workers: the terminal's Ctrl-C does not reach
    # them (the caller stops them, :func:`_stop_group`), and they can be stopped together.
    os.setpgid(0, 0)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    started = time.perf_counter()
    try:
        study = load_study(Path(path), training_sets=options.training_sets)
        result = analyse(
            study,
            out=options.out,
            trials=trials,
            workers=options.workers,
            figures=options.figures,
            report=options.report,
        )
        missing = {str(arm): int(n) for arm, n in getattr(result, "missing", {}).items()}
        payload: dict = {"name": name, "seconds": time.perf_counter() - started, "missing": missing}
    except BaseException as exc:  # reported, then raised again by the caller in its own process
        payload = {"name": name, "error": f"{type(exc).__name__}: {exc}"}
    with contextlib.suppress(OSError):  # the lane was stopped: nobody reads it
        sender.send(payload)
    sender.close()
