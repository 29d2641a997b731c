"""Every message type of the episode format, declared once (format ``groundhog.episode/1``).

Each type is a frozen, keyword-only ``msgspec.Struct`` that forbids unknown fields. The JSON Schema
embedded in every episode is generated from these declarations (:func:`json_schema`), so the
code and the files cannot drift. Schema names are versioned: ``groundhog.<world>.<Type>/<n>``.

Evolution rules (msgspec's): a new field gets a default; a field's type never changes; a change
that breaks either rule bumps the schema version, and readers refuse versions they do not know.
"""

from __future__ import annotations

from typing import Annotated, Any

import msgspec

from policies.swarm import SharedMemory

from .foxglove import FoxgloveGrid, FoxgloveSceneUpdate

__all__ = [
    "EPISODE_FORMAT",
    "RealOutcome",
    "RealPose",
    "SCHEMAS",
    "SUMMARY_FORMAT",
    "TOPICS",
    "ATERecord",
    "AgentStep",
    "ApproachMPM",
    "ApproachSampled",
    "AgentSummary",
    "ArbitrationMsg",
    "BatteryDiedEvent",
    "DeliveryEvent",
    "CONTENTS",
    "EpisodeInfo",
    "EpisodeSummary",
    "Event",
    "FoodPushedEvent",
    "GoalSampled",
    "GrabEvent",
    "GymStep",
    "HeadingChangedEvent",
    "Interaction",
    "NS_PER_STEP",
    "Step",
    "TrafficStep",
    "field_ranges",
    "json_schema",
    "schema_name",
]

EPISODE_FORMAT = "groundhog.episode/1"
SUMMARY_FORMAT = "groundhog.summary/1"
#: Every message of step s is logged at s seconds of simulated time (log time s × 10⁹ ns).
NS_PER_STEP = 1_000_000_000


# Value ranges, declared once: the strict decoder enforces them and the embedded JSON Schema carries
# them (``minimum`` / ``maximum``), so a reader without Groundhog can check them too.
#: An index, a count, a cell coordinate or a step: 0 or more.
Count = Annotated[int, msgspec.Meta(ge=0)]
#: An action code 0..10, or −1 where the source did not record it.
ActionCode = Annotated[int, msgspec.Meta(ge=-1, le=10)]
#: An action a decision-maker proposes or plays: 0..10.
Action = Annotated[int, msgspec.Meta(ge=0, le=10)]
#: A heading 1..8 (E, NE, N, … SE), or 0 where it is not known (real robots, imports).
Heading = Annotated[int, msgspec.Meta(ge=0, le=8)]
#: A weight of the belief of the uncertainty model: a probability.
Probability = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
#: The traffic light or the light an action sets: 0 north–south open, 1 east–west open.
Light = Annotated[int, msgspec.Meta(ge=0, le=1)]
#: A traffic sensor reading: 0 none, 1 low, 2 high.
Reading = Annotated[int, msgspec.Meta(ge=0, le=2)]


class _Message(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True, gc=False):
    """Base of every logged message (acyclic by construction, so not tracked by the cyclic GC)."""


class AgentStep(_Message, frozen=True):
    """One agent in one world step: its state *before* the step, the action it chose, its reward.

    Attributes:
        id: stable agent id (robot id of the map).
        x, y: cell at the start of the step.
        has_food: carrying food at the start of the step.
        battery: battery level at the start of the step (0 = dead).
        heading: hidden true heading 1..8 (for analysis only; policies never see it); 0 where
            it is not known (real robots, imported recordings).
        task: FSM task the action was emitted from, or null for non-FSM policies.
        action: action code 0..10 (STAY, MOVE_E .. MOVE_SE, GRAB, DROP); −1 when not recorded
            (an imported legacy recording, ``content = "states-only"``).
        reward: reward r(s, a, s') of this step.
        virtual: true for a replayed (Groundhog Day) agent, false for a real one.
        personality: the agent's personality (swarm worlds; null in the full-map world).
        memory: the AT&E memory the agent shares after the step (swarm worlds).
    """

    id: Count
    x: Count
    y: Count
    has_food: bool
    battery: Count
    heading: Heading
    task: str | None
    action: ActionCode
    reward: int
    virtual: bool = False
    personality: Count | None = None
    memory: SharedMemory | None = None


class Step(_Message, frozen=True):
    """Topic ``/step``: one message per world step, holding every agent (log time = step s)."""

    step: Count
    agents: list[AgentStep]


class GrabEvent(_Message, tag="grab", tag_field="kind", frozen=True):
    """A GRAB action: success or failure, the cell and the heading of the food there (null: none)."""

    step: Count
    agent: Count
    x: Count
    y: Count
    success: bool
    food_heading: Heading | None


class DeliveryEvent(_Message, tag="delivery", tag_field="kind", frozen=True):
    """Food dropped at home (delivered), with where the food was picked up and its heading."""

    step: Count
    agent: Count
    x: Count
    y: Count
    food_x: Count | None = None
    food_y: Count | None = None
    food_heading: Heading | None = None


class BatteryDiedEvent(_Message, tag="battery_died", tag_field="kind", frozen=True):
    """The battery reached 0 in this step (charged -1000 once)."""

    step: Count
    agent: Count
    x: Count
    y: Count


class FoodPushedEvent(_Message, tag="food_pushed", tag_field="kind", frozen=True):
    """A robot moving onto food pushed it one cell further."""

    step: Count
    agent: Count
    from_x: Count
    from_y: Count
    to_x: Count
    to_y: Count


class HeadingChangedEvent(_Message, tag="heading_changed", tag_field="kind", frozen=True):
    """The hidden heading of an agent changed (time-varying ambiguity)."""

    step: Count
    agent: Count
    old: Heading
    new: Heading


#: Topic ``/events``: any of the event kinds, told apart by ``kind``.
Event = GrabEvent | DeliveryEvent | BatteryDiedEvent | FoodPushedEvent | HeadingChangedEvent


class Interaction(_Message, frozen=True):
    """Topic ``/interactions``: a listener took a snapshot of a neighbour's memory."""

    step: Count
    listener: Count
    speaker: Count
    speaker_virtual: bool
    heard: SharedMemory


class GoalSampled(_Message, tag="goal_sampled", tag_field="kind", frozen=True):
    """θ_G: a search goal was drawn."""

    step: Count
    agent: Count
    x: Count
    y: Count


class ApproachSampled(_Message, tag="approach_sampled", tag_field="kind", frozen=True):
    """θ_A: an approach direction was drawn with these weights over directions 1..8."""

    step: Count
    agent: Count
    direction: Heading
    weights: list[Annotated[float, msgspec.Meta(ge=0.0)]]


class SearchMPM(_Message, tag="search_mpm", tag_field="kind", frozen=True):
    """The search MPM fired after ``empty_goals`` search goals without food."""

    step: Count
    agent: Count
    empty_goals: Count


class ApproachMPM(_Message, tag="approach_mpm", tag_field="kind", frozen=True):
    """θ_A was forgotten after a failed grab at (x, y)."""

    step: Count
    agent: Count
    x: Count
    y: Count


#: Topic ``/ate``: what the AT&E search sampled and when its MPMs fired.
ATERecord = GoalSampled | ApproachSampled | SearchMPM | ApproachMPM


class ArbitrationMsg(_Message, frozen=True):
    """Topic ``/arbitration``: how a multi-model decision-maker chose its action.

    Attributes:
        step, agent: when and who.
        method: ``mv``, ``wmv``, ``hp`` or ``whp``.
        models: the model names, in vote order.
        votes: the action each model proposed.
        weights: belief of the uncertainty model after this step's update.
        scores: the tally of every action (0..10 foraging; 0..1 traffic).
        chosen: the action played.
        beliefs: a summary of each model's own state belief, in model order (traffic: the
            expected queues ``[E m, E n]`` before this step's decision); null where not kept.
    """

    step: Count
    agent: Count
    method: str
    models: list[str]
    votes: list[Action]
    weights: list[Probability]
    scores: list[float]
    chosen: Action
    beliefs: list[list[float]] | None = None


class TrafficStep(_Message, frozen=True):
    """Topic ``/traffic/step``: one decision of the traffic-signal controller (Appendix A).

    Attributes:
        step: t.
        light: the light before the decision (0 = north–south open, 1 = east–west open).
        m, n: cars waiting north–south and east–west before the decision.
        action: the light set (0 or 1).
        observation: the two sensor readings of the queues after the step, ``[north–south,
            east–west]``, each 0 none, 1 low, 2 high.
        reward: −(m + n).
    """

    step: Count
    light: Light
    m: Count
    n: Count
    action: Light
    observation: Annotated[list[Reading], msgspec.Meta(min_length=2, max_length=2)]
    reward: Annotated[int, msgspec.Meta(le=0)]


class GymStep(_Message, frozen=True):
    """Topic ``/gym/step``: one step of a Gymnasium environment (the ``gymnasium`` world).

    ``observation`` and ``action`` are values of the spaces in the episode's ``gym.json``
    attachment (encoded as :mod:`record.episode.gym_spaces` describes); the schema embedded in the
    episode constrains them to those spaces, and validation checks each value exactly.

    Attributes:
        step: t.
        observation: the observation the step began from.
        action: the action taken.
        reward: the reward the environment returned.
        terminated, truncated: whether the episode ended with this step (Gymnasium's two ends).
    """

    step: Count
    observation: Any
    action: Any
    reward: float
    terminated: bool
    truncated: bool


class RealPose(_Message, frozen=True):
    """Topic ``/real/pose``: the raw continuous poses a real trial was discretised from (metres).

    Attributes:
        step: the step (poses observed before its decision).
        robot_x, robot_y: the robot's pose.
        food: every visible puck's ``[x, y]``.
    """

    step: Count
    robot_x: float
    robot_y: float
    food: list[list[float]]


class RealOutcome(_Message, frozen=True):
    """Topic ``/real/outcome`` (live recordings): the robot's discretised state after the action of
    a step — what the next ``/step`` will show as its state before. Written in the same chunk as
    the step, so that a recording cut off before the next decision still knows how its last
    finished step ended (salvage keeps it).

    Attributes:
        step: the step whose outcome this is.
        x, y, has_food, battery: the cell, the magnet's load and the battery after the step.
    """

    step: Count
    x: Count
    y: Count
    has_food: bool
    battery: Count


#: Topic → (schema name, message type) of every topic of format version 1.
TOPICS: dict[str, tuple[str, Any]] = {
    "/step": ("groundhog.foraging.Step/1", Step),
    "/events": ("groundhog.foraging.Event/1", Event),
    "/arbitration": ("groundhog.foraging.Arbitration/1", ArbitrationMsg),
    "/interactions": ("groundhog.foraging.Interaction/1", Interaction),
    "/ate": ("groundhog.foraging.ATE/1", ATERecord),
    "/real/pose": ("groundhog.foraging.RealPose/1", RealPose),
    "/real/outcome": ("groundhog.foraging.RealOutcome/1", RealOutcome),
    "/traffic/step": ("groundhog.traffic.Step/1", TrafficStep),
    "/gym/step": ("groundhog.gym.Step/1", GymStep),
    # Optional visualisation topics with Foxglove's well-known schemas (embedded unchanged).
    "/foxglove/grid": ("foxglove.Grid", FoxgloveGrid),
    "/foxglove/scene": ("foxglove.SceneUpdate", FoxgloveSceneUpdate),
}

#: Schema name → message type.
SCHEMAS: dict[str, Any] = {name: typ for name, typ in TOPICS.values()}


def _foxglove_schema(name: str) -> bytes:
    from ..config.resources import data_dir

    return (data_dir() / "foxglove" / f"{name}.json").read_bytes()


#: Schemas embedded as they are rather than generated from the declared type.
FOREIGN_SCHEMAS = ("foxglove.Grid", "foxglove.SceneUpdate")


def field_ranges(typ: Any) -> dict[str, tuple[int | float | None, int | float | None]]:
    """The declared ``(minimum, maximum)`` of every constrained number field of a message type
    (None: unbounded), for readers that check values without decoding into the type."""
    import msgspec.inspect as mi

    out: dict[str, tuple[int | float | None, int | float | None]] = {}
    info = mi.type_info(typ)
    assert isinstance(info, mi.StructType)
    for f in info.fields:
        t = f.type
        if isinstance(t, mi.UnionType):  # e.g. Count | None
            numbers = [u for u in t.types if isinstance(u, mi.IntType | mi.FloatType)]
            t = numbers[0] if len(numbers) == 1 else t
        if isinstance(t, mi.IntType | mi.FloatType) and (t.ge is not None or t.le is not None):
            out[f.name] = (t.ge, t.le)
    return out


def schema_name(topic: str) -> str:
    """The versioned schema name of ``topic``."""
    return TOPICS[topic][0]


def json_schema(typ: Any, *, title: str | None = None) -> bytes:
    """The JSON Schema embedded for a message type: generated from the declaration (draft 2020-12,
    canonical UTF-8 JSON), or Foxglove's own schema text for the Foxglove topics."""
    if title in FOREIGN_SCHEMAS:
        return _foxglove_schema(title)
    key = (typ, title)
    cached = _SCHEMA_CACHE.get(key)
    if cached is None:
        cached = _SCHEMA_CACHE[key] = _build_schema(typ, title)
    return cached


_SCHEMA_CACHE: dict[tuple[Any, str | None], bytes] = {}


def _build_schema(typ: Any, title: str | None) -> bytes:
    schema = msgspec.json.schema(typ)
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}
    if title is not None:
        schema["title"] = title
    return msgspec.json.encode(schema, order="sorted")


# -- metadata records ----------------------------------------------------------------------------


class _Meta(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Base of the metadata records (stored as MCAP metadata: a map of strings)."""


class EpisodeInfo(_Meta, frozen=True):
    """Metadata record ``episode`` — the first record after the header.

    Attributes:
        format: ``groundhog.episode/1``.
        episode_id: stable id ``<study>/<arm>/<trial:06d>``.
        study, arm: where the episode belongs; ``group`` and ``column`` are the arm's row group and
            table column in the study's comparison tables.
        world: the world kind (e.g. ``foraging-fullmap``).
        policy: the decision-maker (e.g. ``fsm``, ``mdp``, ``mm-mdp``).
        true_model: the label of the hidden ambiguity setting (e.g. ``T2^t``).
        trial: trial index within the arm.
        seed_entropy: root entropy of ``numpy.random.SeedSequence``.
        spawn_key: the trial's spawn key ``(arm index, trial)``; the world draws from child 0 and
            agent *i* from child ``i + 1``.
        steps: number of world steps the trial runs.
        agents: number of agents.
        code_version: version of the groundhog package that wrote the file.
        scenario_sha256: sha256 of the ``scenario.toml`` attachment.
        replayed: ids and sha256 of replayed prior episodes (empty unless Groundhog Day).
        content: what the file holds — ``full`` (every step, as recorded or simulated),
            ``states-only`` (per-step states without actions or rewards: an imported legacy
            Groundhog Day recording; actions are −1) or ``summary-only`` (no ``/step`` at all: an
            imported legacy results file).
        source: where an imported episode came from (``<kind>:<file name>`` and the file's
            sha256); empty for episodes this package simulated or recorded live.
    """

    format: str
    episode_id: str
    study: str
    arm: str
    group: str
    column: str
    world: str
    policy: str
    true_model: str
    trial: Count
    seed_entropy: int
    spawn_key: list[int]
    steps: Count
    agents: Count
    code_version: str
    scenario_sha256: str
    replayed: list[str] = []
    content: str = "full"
    source: str = ""


CONTENTS = ("full", "states-only", "summary-only")


class AgentSummary(_Meta, frozen=True):
    """Per-agent outcome of a trial.

    Attributes:
        id: agent id.
        U: accumulated reward, the sum of the rewards of every step (null when the source of an
            imported episode did not record rewards).
        food_delivered: food dropped at home.
        failed_grabs: GRAB actions that did not end with food in hand (null: not recorded).
        battery_died: the battery reached 0 at least once (even if later recharged).
        home_visits: entries into home from outside.
        distance: steps in which the agent's cell changed.
        final_x, final_y, final_has_food, final_battery: state after the last step (null: not
            recorded by the source of an imported episode).
    """

    id: Count
    U: float | None
    food_delivered: Count
    failed_grabs: Count | None
    battery_died: bool
    home_visits: Count
    distance: Count
    final_x: Count | None
    final_y: Count | None
    final_has_food: bool | None
    final_battery: Count | None


class EpisodeSummary(_Meta, frozen=True):
    """Metadata record ``summary`` — written last; its absence marks an unfinished trial.

    Attributes:
        format: ``groundhog.summary/1``.
        steps_run: world steps completed.
        agents: one :class:`AgentSummary` per agent, in id order.
        U_total: sum of U over agents (null when U is not recorded).
        food_delivered_total: food delivered by all agents.
        salvaged: true when rebuilt from the complete steps of a crashed recording.
    """

    format: str
    steps_run: Count
    agents: list[AgentSummary]
    U_total: float | None
    food_delivered_total: Count
    salvaged: bool = False
