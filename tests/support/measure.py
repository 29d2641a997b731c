"""Running a ``groundhog`` command in a fresh process and measuring what it cost."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.conftest import REPO

_MEASURED = """
import json, resource, sys
from groundhog.cli import main
code = main(sys.argv[1:])
me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
cpu = me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime
# VmHWM, not ru_maxrss: Linux carries the forked parent's peak across exec into ru_maxrss
peak = int(next(l for l in open("/proc/self/status") if l.startswith("VmHWM")).split()[1]) / 1024
sys.stderr.write("RUSAGE " + json.dumps([code, cpu, peak]) + "\\n")
sys.exit(code)
"""


def measured(args: list[str], timeout: float = 60) -> tuple[int, str, float, float]:
    """Run ``groundhog ARGS`` in a fresh process: (exit code, its output, its CPU seconds — its own
    workers included — and its peak RSS in MB). A command that stalls runs into ``timeout``; CPU
    time, unlike wall time, does not depend on what else the machine runs."""
    proc = subprocess.run(
        [sys.executable, "-c", _MEASURED, *args], capture_output=True, text=True, timeout=timeout, cwd=REPO
    )
    err, _, usage = proc.stderr.rpartition("RUSAGE ")
    if not usage:
        return proc.returncode, proc.stdout + proc.stderr, float("nan"), float("nan")
    code, cpu, peak = json.loads(usage)
    return code, proc.stdout + err, cpu, peak
