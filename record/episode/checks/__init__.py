"""Does an episode's content hold together? The semantic half of ``groundhog datasets validate``.

A file can be structurally perfect — every CRC right, every message of its declared type — and
still lie: a summary with a forged U, a ``trial`` that is not the one in its id or file name, a
``scenario.toml`` that is not the one whose hash the episode records, a queue longer than the
scenario allows. What a file's own content implies is checked here, against what it says:

* **identity** — the episode id is ``<study>/<arm>/<trial>`` of its own fields, the arm of
  an episode a study recorded is its group and column (``<group>-<column>``, ``.set<r>`` for a
  further Groundhog Day training set, ``.training`` for a training stage; live and imported arms
  are named freely); inside a dataset
  (``…/episodes/<arm>/trial-NNNNNN.mcap`` or ``…/training/…``) the folder is the arm and the name
  the trial; a simulated episode's spawn key ends with its trial; the stored ``scenario.toml``
  hashes to ``scenario_sha256``;
* **provenance** (:mod:`.provenance`) — what an episode claims to be cannot switch a check off:
  an import carries its importer's source prefix (``ros2-bag:``, ``legacy-npz:``) and its
  ``import.json`` note; a live real trial its ``/real/pose`` and ``/real/outcome`` topics with a
  pose per step; the world is its scenario's, the policy and true model its scenario's, and the
  steps run the scenario's steps unless the episode was salvaged. A summary-only import is the one
  kind no check can recompute: it is counted as unverifiable, and ``analyze`` says how many;
* **the map** (:mod:`.attachments`) — a scenario naming a bundled map carries exactly that map
  (with its robot layout) as ``map.txt``; a study's own map is bound where the study is known
  (:class:`ArmIdentity`: ``analyze``, ``replay verify --study``), with the arm's scenario and
  stream index, which is what exposes arms relabelled consistently;
* **the summary** — recomputed from the steps and events by the very function that wrote it
  (:func:`record.episode.summary.summarize_arrays`; states only for the original's recordings)
  and compared field by field, for every episode, imports included;
* **the rules every trial obeys** (:mod:`.foraging`, :mod:`.rules`, :mod:`.traffic`) — cells on
  the map and off obstacles, start cells and batteries as the scenario sets them, batteries below
  the scenario's size and moving as the world's battery rule says, at most one cell of movement
  per step (simulated worlds: a tracked real robot may jump), every grab and delivery event
  backed by the GRAB or DROP action of that agent in that step, food carried only after a grab
  and until a delivery, ``battery_died`` exactly when a battery reaches 0, the food layer followed
  through the events, and — in simulated worlds — exactly one grab event per GRAB of an agent not
  carrying food and one delivery per DROP at home of an agent carrying food; replayed (virtual)
  agents of a Groundhog Day trial as many as the episodes replayed, on the map, off obstacles;
  a multi-model decision's ``chosen`` action the action played; for the traffic world, one
  controller, the light each step is the previous action, queues within ``0 … c_max`` moving by
  at most one car, the reward ``−(m + n)``, no foraging counts in its summary.

Value ranges that need no context (action codes, headings, sensor readings) are declared on the
message types themselves (:mod:`record.episode.schema`) and enforced by the strict decoder. What
cannot be checked without re-simulating — whether the draws were the seed's, whether the actions
were the policy's — is ``groundhog replay verify``'s job.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import EpisodeError
from ..schema import NS_PER_STEP
from .attachments import check_named_map, scenario_of
from .foraging import TABLE_FIELDS, TASK_CODES, StepArrays, check_foraging, step_arrays
from .gym import check_gym
from .identity import ArmIdentity, check_arm, check_identity
from .provenance import SIMULATED_WORLDS, check_provenance, unverifiable
from .traffic import check_traffic

__all__ = [
    "ArmIdentity",
    "check_arm",
    "TABLE_FIELDS",
    "SIMULATED_WORLDS",
    "TASK_CODES",
    "StepArrays",
    "check_arbitration",
    "check_content",
    "check_foraging",
    "check_identity",
    "check_traffic",
    "check_provenance",
    "step_arrays",
    "unverifiable",
]


def check_content(episode: Any, steps: StepArrays | None, events: Sequence[tuple[int, Any]]) -> None:
    """Every check of this module on a read episode (:class:`record.episode.Episode`): CRCs
    present, identity, then the world's rules and the summary. ``steps`` are its real agents' step
    arrays (ignored for the traffic world, whose ``/traffic/step`` is decoded here), ``events`` its
    ``(log time, event)`` pairs of ``/events``.

    Raises:
        EpisodeError: the first claim the content does not bear out.
    """
    path, info, summary = episode.path, episode.info, episode.summary
    if episode.missing_crcs:
        raise EpisodeError(
            path,
            f"{episode.missing_crcs[0]} has no CRC (0: not computed), so its content "
            "cannot be checked; Groundhog always writes CRCs",
        )
    check_identity(path, info, episode.attachments)
    scenario = scenario_of(path, episode.attachments)
    poses = len(episode.payloads("/real/pose")) if "/real/pose" in episode.topics else 0
    salvaged = summary is not None and summary.salvaged
    check_provenance(path, info, scenario, episode.topics, episode.attachments, poses, salvaged=salvaged)
    check_named_map(path, scenario, episode.attachments)
    if summary is None or info.content == "summary-only":
        return
    if info.world == "gymnasium":
        check_gym(path, info, summary, episode.decode_all("/gym/step"), episode.attachments)
        return
    if info.world == "traffic":
        traffic = episode.decode_all("/traffic/step")
        check_traffic(path, info, summary, traffic, episode.attachments)
        actions = np.array([[s.action] for s in traffic], dtype=np.int64).reshape(len(traffic), 1)
    elif steps is not None:
        check_foraging(path, info, summary, steps, events, episode.attachments)
        actions = steps.action
    else:
        return
    if "/arbitration" in episode.topics:
        check_arbitration(path, episode.timed("/arbitration"), actions, info.content == "full")


def check_arbitration(path: Path, votes: Sequence[tuple[int, Any]], actions: np.ndarray, full: bool) -> None:
    """Every vote of a multi-model decision-maker in the step of its log time, of an agent that
    acts, and — where actions are recorded — choosing the action that agent played."""
    steps, agents = actions.shape
    for log_time, vote in votes:
        if log_time != vote.step * NS_PER_STEP or not 0 <= vote.step < steps or not 0 <= vote.agent < agents:
            raise EpisodeError(
                path,
                f"field step/agent: {vote.step}/{vote.agent} is no agent's step of its log time",
                topic="/arbitration",
                log_time=log_time,
            )
        played = int(actions[vote.step, vote.agent])
        if full and vote.chosen != played:
            raise EpisodeError(
                path,
                f"field chosen: {vote.chosen}, but the action played is {played}",
                topic="/arbitration",
                log_time=log_time,
            )
        if len(vote.votes) != len(vote.models) or len(vote.weights) != len(vote.models):
            raise EpisodeError(
                path,
                f"{len(vote.votes)} votes and {len(vote.weights)} weights for {len(vote.models)} models",
                topic="/arbitration",
                log_time=log_time,
            )
