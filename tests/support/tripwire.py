"""A module that must never be imported because of a study file or a dataset: importing it writes
``$GROUNDHOG_TRIPWIRE`` (tests/record/test_external_policies.py)."""

import os
from pathlib import Path

Path(os.environ.get("GROUNDHOG_TRIPWIRE", "tripwire-imported")).write_text("imported\n")


def factory(observation_space, action_space, seed):  # pragma: no cover - never reached
    raise AssertionError("imported")
