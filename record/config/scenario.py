"""Scenario (one arm) configuration: typed, frozen, validated; decoded from TOML, never executed.

A scenario is what one trial runs: a world, a map, the hidden ambiguity (true model), a policy and
its parameters, and the number of steps. Study files (:mod:`record.config.study`) build scenarios by
layering ``[defaults]``, a column and a group; the fully resolved scenario is attached to every
episode as ``scenario.toml``.
"""

from __future__ import annotations

import hashlib
import math
import re
from typing import Any, Literal

import msgspec

from policies.swarm import AfterDrop, AvoidanceMode, ListenRule, SearchMPMRule, ThetaG

__all__ = [
    "SCENARIO_TYPES",
    "ExternalPolicy",
    "FSMPolicy",
    "GymnasiumScenario",
    "RandomPolicy",
    "FixedTimePolicy",
    "MultiModelPOMDPPolicy",
    "SinglePOMDPPolicy",
    "TrafficPolicySpec",
    "TrafficScenario",
    "FullMapScenario",
    "MCTSPolicy",
    "MDPPolicy",
    "MultiModelMDPPolicy",
    "PolicySpec",
    "Scenario",
    "patch_type",
    "policy_name",
    "scenario_sha256",
    "scenario_toml",
]

ModelName = Literal["T0", "T1", "T2", "T3", "T4"]
_DEFAULT_MODELS: list[ModelName] = ["T0", "T1", "T2", "T3", "T4"]


class _Config(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    pass


#: The largest values a scenario may ask for, each far beyond every study of the dissertation (100–300
#: steps, batteries of 10–60, perception 1–3, c_max 5, 100 MCTS simulations) and below what would
#: exhaust a workstation: a value beyond is refused when the study is loaded, with the reason.
LIMITS = {
    "steps": (100_000, "an episode holds every step; 100,000 steps of 12 robots are about 300 MB"),
    "battery_size": (100_000, "battery levels beyond any robot's"),
    "perception_range": (1_000, "the whole map is in range long before"),
    "c_max": (
        30,
        "the traffic POMDP has 2·(c_max + 1)² states and dense tables: c_max 30 needs about 60 MB"
        " per model, and solving it takes minutes",
    ),
    "iterations": (1_000_000, "simulations per decision; 10⁶ already take about a second each"),
    "depth": (1_000, "search depth"),
    "max_iterations": (10_000_000, "solver sweeps"),
    "replay_count": (10_000, "episodes replayed per trial"),
    "beliefs": (100_000, "belief points of Perseus; each backs up every α-vector"),
}


def _within_limits(config: msgspec.Struct) -> None:
    for name in config.__struct_fields__:  # TOML has nan and inf; no setting of a scenario is either
        value = getattr(config, name)
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value}")
    for name, (limit, why) in LIMITS.items():
        value = getattr(config, name, None)
        if isinstance(value, int) and value > limit:
            raise ValueError(f"{name} = {value} is beyond the limit of {limit:,} ({why})")


class FSMPolicy(_Config, tag="fsm", tag_field="kind", kw_only=True, frozen=True):
    """FSM baseline. ``selection``: ``weighted`` (personality 1) or ``nearest`` (0)."""

    selection: Literal["weighted", "nearest"] = "weighted"


class _Solver(_Config, kw_only=True, frozen=True):
    solver: Literal["value-iteration", "policy-iteration"] = "value-iteration"
    gamma: float = 0.9
    epsilon: float = 1.0
    max_iterations: int = 10000
    t2_west_grab: float = 0.5

    def __post_init__(self) -> None:
        _within_limits(self)
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1), got {self.gamma}")
        if not self.epsilon > 0.0:
            raise ValueError(f"epsilon must be positive, got {self.epsilon}")
        if not 0.0 <= self.t2_west_grab <= 1.0:
            raise ValueError(f"t2_west_grab must be a probability, got {self.t2_west_grab}")


class MDPPolicy(_Solver, tag="mdp", tag_field="kind", kw_only=True, frozen=True):
    """Single MDP robot playing the solved policy of ``model``."""

    model: Literal["T0", "T1", "T2", "T3", "T4"] = "T0"


class MultiModelMDPPolicy(_Solver, tag="mm-mdp", tag_field="kind", kw_only=True, frozen=True):
    """Multi-model MDP: one solved policy per model, BUM, and an arbitration rule."""

    arbitration: Literal["mv", "wmv", "hp", "whp"]
    models: list[Literal["T0", "T1", "T2", "T3", "T4"]] = msgspec.field(default_factory=lambda: list(_DEFAULT_MODELS))


class MCTSPolicy(_Solver, tag="mcts", tag_field="kind", kw_only=True, frozen=True):
    """UCT on the decision-maker's model (an extra baseline the dissertation describes but never ran).

    ``iterations`` simulations per decision, UCB1 constant ``exploration``, maximum depth
    ``depth``, returns discounted by ``gamma``; rollouts ``safe-random``, ``random`` or ``fsm``;
    ``leaf = "value-iteration"`` ends each simulation in the model's own VI value.
    """

    model: Literal["T0", "T1", "T2", "T3", "T4"] = "T0"
    iterations: int = 100
    exploration: float = 30.0
    depth: int = 3
    final: Literal["mean", "visits"] = "mean"
    rollout: Literal["safe-random", "random", "fsm"] = "safe-random"
    leaf: Literal["none", "value-iteration"] = "value-iteration"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.iterations < 1 or self.depth < 1:
            raise ValueError("iterations and depth must be at least 1")


class ExternalPolicy(_Config, tag="external", tag_field="kind", kw_only=True, frozen=True):
    """A decision-maker Groundhog does not ship: a trained policy, a planner, a controller of yours.

    A study names it only by ``name`` (a label for tables and the episode's ``policy`` field); the
    code behind it is named on the command line (``groundhog record STUDY --policy ARM=module:factory``)
    or in the API (``record_study(..., policies={arm: factory})``), never in a study file or a
    dataset, so a received study cannot make Groundhog import anything.
    """

    name: str

    def __post_init__(self) -> None:
        if not _LABEL.fullmatch(self.name):
            raise ValueError(
                f"an external decision-maker's name is 1-64 letters, digits, '.', '_' or '-', got {self.name!r}"
            )


_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")

PolicySpec = FSMPolicy | MDPPolicy | MultiModelMDPPolicy | MCTSPolicy | ExternalPolicy


class FullMapScenario(_Config, tag="foraging-fullmap", tag_field="world", kw_only=True, frozen=True):
    """A full-map foraging trial (the 5x5 single-robot studies).

    Attributes:
        map: a map name in ``data/maps`` (without ``.txt``) or a path to a text map.
        true_model: label of the hidden ambiguity the map encodes (e.g. ``T2^t``).
        steps: world steps per trial.
        battery_size: battery levels B (full = B − 1).
        heading: hidden true heading of every robot (1 = E).
        policy: the decision-maker.
        reward_fallthrough: reward of the table's "anything else" row (0 HEAD, −10000 April 2022).
    """

    map: str
    policy: PolicySpec
    true_model: str = ""
    steps: int = 100
    battery_size: int = 10
    heading: int = 1
    reward_fallthrough: int = 0

    def __post_init__(self) -> None:
        _within_limits(self)
        if self.steps <= 0:
            raise ValueError(f"steps must be positive, got {self.steps}")
        if self.battery_size < 2:
            raise ValueError(f"battery_size must be at least 2, got {self.battery_size}")
        if not 1 <= self.heading <= 8:
            raise ValueError(f"heading must be 1..8, got {self.heading}")


class AgentGroup(_Config, kw_only=True, frozen=True):
    """``count`` robots of one personality; groups take consecutive robot ids in order. One group
    may leave ``count`` out: it takes every robot of the layout the others leave.

    Personalities: 13, 14, 15 — AT&E search FSM without local interactions, heading
    E, N, W; 16, 17, 18 — the same with local interactions.
    """

    personality: Literal[13, 14, 15, 16, 17, 18]
    count: int | None = None

    def __post_init__(self) -> None:
        if self.count is not None and self.count <= 0:
            raise ValueError(f"count must be positive, got {self.count}")

    def words(self) -> str:
        """The group in words: ``8 robots: AT&E search FSM with local interactions, heading E (personality 16)``."""
        who = f"{self.count} robot{'s' if self.count != 1 else ''}" if self.count else "the layout's other robots"
        local = "without" if self.personality <= 15 else "with"
        heading = "ENW"[(self.personality - 13) % 3]
        return f"{who}: AT&E search FSM {local} local interactions, heading {heading} (personality {self.personality})"


#: Swarm-world switches (see :mod:`record.worlds.swarm`); the first value is the code at HEAD.
HeadingChange = Literal["plus2", "plus4"]
OutOfMap = Literal["obstacle", "omit"]
Terminal = Literal["freeze", "none"]
BatteryRule = Literal["before-move", "after-move"]


class SwarmScenario(_Config, tag="foraging-swarm", tag_field="world", kw_only=True, frozen=True):
    """An unknown-map swarm foraging trial (25x25 maps; AT&E and its baseline).

    Attributes:
        map: the food map (name in ``data/maps`` or path); ``robots``: the robot start layout map
            (omit when the map holds the robots itself).
        agents: the robots, as groups of a personality.
        true_model: label of the hidden ambiguity (e.g. ``Model 1``).
        steps, battery_size, perception_range: trial length, battery levels, perception radius.
        food_pushing: the approach-direction ambiguity.
        heading_change_times, heading_change: time-varying ambiguity (``plus2`` or ``plus4``).
        out_of_map: perception of cells outside the map (``obstacle`` at HEAD, ``omit`` before).
        food_respawn, terminal: see :mod:`record.worlds.swarm`.
        theta_g, search_mpm, listen_rule, after_drop, reached_latch, avoidance, footprint: AT&E
            switches (see :mod:`policies.swarm.ate`).
        battery_rule: ``before-move`` (the simulator's transition model B: the cell a robot leaves
            decides) or ``after-move`` (the real robot's interface: the cell it arrives on).
        reward_fallthrough: reward of the "anything else" row.
        replay_mode: Groundhog Day — ``individual``: every trial replays ``replay_count`` training
            episodes recorded independently; ``recursive``: training trial k replays trials
            0..k−1; ``none`` (default): no virtual agents. Training episodes are this scenario
            without replay (individual) or with the earlier training trials (recursive), recorded
            under ``OUT/<study>/training/<arm>/`` before the arm itself.
        replay_allow_short: accept prior episodes shorter than the trial.
    """

    map: str
    agents: list[AgentGroup]
    robots: str = ""
    true_model: str = ""
    steps: int = 300
    battery_size: int = 50
    perception_range: int = 2
    food_pushing: bool = True
    heading_change_times: list[int] = msgspec.field(default_factory=list)
    heading_change: HeadingChange = "plus2"
    out_of_map: OutOfMap = "obstacle"
    food_respawn: bool = False
    terminal: Terminal = "freeze"
    theta_g: ThetaG = "code"
    search_mpm: SearchMPMRule = "own"
    listen_rule: ListenRule = "carrying-first"
    after_drop: AfterDrop = "go_to_init"
    reached_latch: bool = True
    avoidance: AvoidanceMode = "original"
    footprint: int = 1
    battery_rule: BatteryRule = "before-move"
    reward_fallthrough: int = 0
    replay_mode: Literal["none", "individual", "recursive"] = "none"
    replay_count: int = 8
    replay_allow_short: bool = False

    def __post_init__(self) -> None:
        _within_limits(self)
        if self.replay_count <= 0:
            raise ValueError(f"replay_count must be positive, got {self.replay_count}")
        if self.steps <= 0:
            raise ValueError(f"steps must be positive, got {self.steps}")
        if self.battery_size < 2:
            raise ValueError(f"battery_size must be at least 2, got {self.battery_size}")
        if self.perception_range < 0:
            raise ValueError(f"perception_range must be non-negative, got {self.perception_range}")
        if not self.agents:
            raise ValueError("agents must list at least one group")
        if self.footprint < 1:
            raise ValueError(f"footprint must be at least 1, got {self.footprint}")

    @property
    def personalities(self) -> list[int]:
        """Personality of every robot, in id order (counts resolved, see :meth:`with_robots`)."""
        if any(g.count is None for g in self.agents):
            raise ValueError("agent counts are not resolved; call with_robots(n) first")
        return [g.personality for g in self.agents for _ in range(g.count or 0)]

    def with_robots(self, n: int) -> SwarmScenario:
        """The scenario with the one open ``count`` set so that the groups cover ``n`` robots."""
        open_groups = [g for g in self.agents if g.count is None]
        fixed = sum(g.count for g in self.agents if g.count is not None)
        if len(open_groups) > 1:
            raise ValueError("at most one agent group may leave out its count")
        if open_groups:
            if fixed >= n:
                raise ValueError(f"the agent counts already cover {fixed} of the {n} robots of the map")
            agents = [g if g.count is not None else msgspec.structs.replace(g, count=n - fixed) for g in self.agents]
            return msgspec.structs.replace(self, agents=agents)
        if fixed != n:
            raise ValueError(f"the agents list {fixed} robots but the map starts {n}")
        return self


class FixedTimePolicy(_Config, tag="fixed-time", tag_field="kind", kw_only=True, frozen=True):
    """The fixed-time signal: switch every ``k`` steps (or, ``actuated``, on the sensor readings)."""

    k: int = 4
    actuated: bool = False

    def __post_init__(self) -> None:
        if self.k < 1:
            raise ValueError(f"k must be at least 1, got {self.k}")


class _POMDPSolver(_Config, kw_only=True, frozen=True):
    """How a decision-maker's POMDP is solved (point-based Perseus; the policy cache keys on all of it)."""

    solver: Literal["perseus"] = "perseus"
    beliefs: int = 1000
    solver_seed: int = 0
    tolerance: float = 1e-6
    with_light: bool = False
    solve_observations: Literal["normalised", "as-printed"] = "normalised"

    def __post_init__(self) -> None:
        _within_limits(self)
        if self.beliefs < 1:
            raise ValueError(f"beliefs must be positive, got {self.beliefs}")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be positive, got {self.tolerance}")


TransitionName = Literal["T0", "T1", "T2", "T3", "T4"]
ObservationName = Literal["O0", "O1"]
_KNOWN_PAIRS = [f"{t}/{o}" for t in ("T0", "T1", "T2", "T3") for o in ("O0", "O1")]


class SinglePOMDPPolicy(_POMDPSolver, tag="pomdp", tag_field="kind", kw_only=True, frozen=True):
    """One POMDP decision-maker for the model pair (``transition``, ``observation``)."""

    transition: TransitionName = "T0"
    observation: ObservationName = "O0"


class MultiModelPOMDPPolicy(_POMDPSolver, tag="mm-pomdp", tag_field="kind", kw_only=True, frozen=True):
    """Multi-model POMDP: one decision-maker per ``"T/O"`` pair, MV or WMV arbitration."""

    arbitration: Literal["mv", "wmv"]
    models: list[str] = msgspec.field(default_factory=lambda: list(_KNOWN_PAIRS))

    def __post_init__(self) -> None:
        super().__post_init__()
        for m in self.models:
            t, _, o = m.partition("/")
            if t not in ("T0", "T1", "T2", "T3", "T4") or o not in ("O0", "O1"):
                raise ValueError(f"model {m!r} is not a pair like 'T0/O0' of T0..T4 and O0..O1")
        if not self.models:
            raise ValueError("models must list at least one pair")


TrafficPolicySpec = FixedTimePolicy | SinglePOMDPPolicy | MultiModelPOMDPPolicy | ExternalPolicy


class TrafficScenario(_Config, tag="traffic", tag_field="world", kw_only=True, frozen=True):
    """A trial of the traffic-signal POMDP (dissertation Appendix A).

    Attributes:
        true_transition, true_observation: the world's hidden models (T0–T4, O0–O1).
        policy: the signal controller.
        c_max: largest queue per direction.
        steps: decision steps per trial.
        discount: γ of the decision-makers' POMDPs.
        boundary: queues at 0 and c_max ``saturate`` (default) or ``renormalise`` the in-range moves.
        t4: the T4 table ``corrected`` (0.40) or ``as-printed`` (0.04; refused, it does not sum to 1).
        initial_belief: the decision-makers' belief at step 0: ``point`` (on the true start) or ``uniform``.
    """

    policy: TrafficPolicySpec
    true_transition: TransitionName = "T0"
    true_observation: ObservationName = "O0"
    true_model: str = ""
    c_max: int = 5
    steps: int = 200
    discount: float = 0.95
    boundary: Literal["saturate", "renormalise"] = "saturate"
    t4: Literal["corrected", "as-printed"] = "corrected"
    initial_belief: Literal["point", "uniform"] = "point"

    def __post_init__(self) -> None:
        _within_limits(self)
        if self.c_max < 1:
            raise ValueError(f"c_max must be at least 1, got {self.c_max}")
        if self.steps <= 0:
            raise ValueError(f"steps must be positive, got {self.steps}")
        if not 0 < self.discount < 1:
            raise ValueError(f"discount must lie in (0, 1), got {self.discount}")


class RandomPolicy(_Config, tag="random", tag_field="kind", kw_only=True, frozen=True):
    """Uniformly random actions (the action space's own sampler, seeded from the agent's stream each
    trial): the baseline any Gymnasium environment has."""


#: A Gymnasium environment's constructor argument as a study file may give it: a scalar.
GymArgument = bool | int | float | str
_ENV_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_./-]{0,127}")


class GymnasiumScenario(_Config, tag="gymnasium", tag_field="world", kw_only=True, frozen=True):
    """A trial of any registered Gymnasium environment (the generic world, :mod:`record.worlds.gym_env`).

    Attributes:
        env_id: a registered id (``CartPole-v1``, ``FrozenLake-v1`` …). An id naming a module
            (``module:Env-v0``) is refused: a study file never makes Groundhog import code.
        kwargs: the environment's constructor arguments (scalars), e.g. ``{is_slippery = false}``.
        policy: ``random`` (the baseline) or ``external`` (your decision-maker).
        steps: the most steps of a trial; the environment's own time limit or termination may end
            it earlier (the episode records how many it ran).
        sticky_action: the probability that the previous action is repeated instead of the one
            chosen (Gymnasium's ``StickyAction`` wrapper): a perturbation to study resilience under.
        true_model: a label of the condition, as in the other worlds.
    """

    env_id: str
    policy: RandomPolicy | ExternalPolicy
    kwargs: dict[str, GymArgument] = msgspec.field(default_factory=dict)
    steps: int = 1000
    sticky_action: float = 0.0
    true_model: str = ""

    def __post_init__(self) -> None:
        _within_limits(self)
        if not _ENV_ID.fullmatch(self.env_id):
            raise ValueError(
                f"env_id must be a registered Gymnasium id (letters, digits, '_', '.', '/', '-'), got {self.env_id!r}"
            )
        if self.steps <= 0:
            raise ValueError(f"steps must be positive, got {self.steps}")
        if not 0.0 <= self.sticky_action < 1.0:
            raise ValueError(f"sticky_action must be a probability below 1, got {self.sticky_action}")
        if len(self.kwargs) > 32 or not all(k.isidentifier() for k in self.kwargs):
            raise ValueError("kwargs holds at most 32 arguments, each named by a Python identifier")
        if any(isinstance(v, str) and len(v) > 256 for v in self.kwargs.values()):
            raise ValueError("a kwargs string is at most 256 characters")


Scenario = FullMapScenario | SwarmScenario | TrafficScenario | GymnasiumScenario

#: world name → scenario type.
SCENARIO_TYPES: dict[str, Any] = {
    "foraging-fullmap": FullMapScenario,
    "foraging-swarm": SwarmScenario,
    "traffic": TrafficScenario,
    "gymnasium": GymnasiumScenario,
}


def patch_type(scenario_type: Any) -> Any:
    """A struct with the fields of ``scenario_type``, every one optional (for study layers)."""
    cached = _PATCHES.get(scenario_type)
    if cached is not None:
        return cached
    fields = []
    for f in msgspec.structs.fields(scenario_type):
        if f.name == "world":
            continue
        fields.append((f.name, f.type | msgspec.UnsetType, msgspec.UNSET))
    patch = msgspec.defstruct(
        f"{scenario_type.__name__}Patch",
        fields,
        kw_only=True,
        frozen=True,
        forbid_unknown_fields=True,
        module=__name__,
    )
    _PATCHES[scenario_type] = patch
    return patch


_PATCHES: dict[Any, Any] = {}


#: Keys added after episodes were first recorded, with their defaults: written into a scenario's TOML
#: only when set otherwise, so a scenario that does not use them keeps the ``scenario.toml`` (and the
#: sha256 that resuming and ``replay verify`` compare) its episodes always had.
LATER_KEYS: dict[str, object] = {"battery_rule": "before-move"}


def scenario_toml(scenario: Scenario) -> str:
    """The resolved scenario as TOML (the ``scenario.toml`` attachment)."""
    data = msgspec.to_builtins(scenario)
    for key, default in LATER_KEYS.items():
        if key in data and data[key] == default:
            del data[key]
    return msgspec.toml.encode(data).decode("utf-8")


def scenario_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def policy_name(scenario: Scenario) -> str:
    """Short name of a scenario's policy for the ``episode`` record (e.g. ``mm-mdp/wmv``, ``ate``)."""
    if isinstance(scenario, GymnasiumScenario):
        return f"external/{scenario.policy.name}" if isinstance(scenario.policy, ExternalPolicy) else "random"
    if isinstance(scenario, TrafficScenario):
        signal = scenario.policy
        if isinstance(signal, ExternalPolicy):
            return f"external/{signal.name}"
        if isinstance(signal, FixedTimePolicy):
            return "fixed-time/actuated" if signal.actuated else f"fixed-time/{signal.k}"
        if isinstance(signal, SinglePOMDPPolicy):
            return f"pomdp/{signal.transition}/{signal.observation}"
        return f"mm-pomdp/{signal.arbitration}"
    if isinstance(scenario, SwarmScenario):
        kinds = sorted({"ate" if p >= 16 else "ate-baseline" for p in scenario.personalities})  # 16–18 listen
        return "+".join(kinds)
    spec = scenario.policy
    if isinstance(spec, ExternalPolicy):
        return f"external/{spec.name}"
    if isinstance(spec, MultiModelMDPPolicy):
        return f"mm-mdp/{spec.arbitration}"
    if isinstance(spec, MCTSPolicy):
        return f"mcts/{spec.model}"
    if isinstance(spec, MDPPolicy):
        return f"mdp/{spec.model}"
    return f"fsm/{spec.selection}"
