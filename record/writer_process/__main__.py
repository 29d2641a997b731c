"""``python -m record.writer_process``: the helper process (:mod:`record.writer_process`)."""

from __future__ import annotations

from .helper import main

main()
