"""``groundhog/TrafficSignal-v0``: the traffic-signal intersection of dissertation Appendix A as a
Gymnasium environment.

The world is :mod:`record.worlds.traffic` — two queues (north–south ``m``, east–west ``n``, 0 …
``c_max``), a light the controller sets each step, the true transition model (T0–T4) moving the
queues and the true observation model (O0–O1) reading them through two three-level sensors —
unchanged; this module lets any controller drive it one light at a time.

* **Observation** — the sensor reading only, ``MultiDiscrete([3, 3])``: north–south and east–west
  levels 0 (low), 1 (medium), 2 (high). The true queues and light are never in it; they are in
  ``info`` (``m``, ``n``, ``light``) and in the recorded episode. The intersection starts empty
  with light 0 and no reading has been taken: ``reset`` returns ``[0, 0]``, the level of empty
  queues, without a sensor draw (the runner's streams draw none either).
* **Action** — ``Discrete(2)``: 0 opens north–south, 1 east–west.
* **Reward** — ``−(m + n)`` of the state before the step.
* **End** — ``truncated`` after the scenario's ``steps``; nothing in the task is terminal.
* **Seeding and conditions** — as ``groundhog/Forage-v0``: one arm of a study (``study=``,
  ``arm=``; ``reset(options={"arm": ...})`` moves to another arm of the study, whose ``c_max``
  must be the same), the runner's random streams (``SeedSequence(seed, spawn_key=(arm index,
  trial, 0))``), ``reset()`` without a seed is the next trial.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import msgspec
import numpy as np

from policies.traffic import TrafficArbitration
from record.config import Study, TrafficScenario
from record.episode.schema import EpisodeInfo, EpisodeSummary, TrafficStep
from record.run.external import traffic_spaces
from record.run.loops import arbitration_message, traffic_summary
from record.run.seeding import trial_generators
from record.worlds.traffic import TrafficWorld

from .arms import next_trial, study_arm, study_episode_header
from .errors import EnvError

__all__ = ["TrafficSignalEnv"]

_OPTIONS = frozenset({"arm", "trial"})
_ID = "groundhog/TrafficSignal-v0"


class TrafficSignalEnv(gymnasium.Env[np.ndarray, np.int64]):
    """The intersection of a traffic study arm (see the module).

    Args:
        study: a bundled study's name, a study file, or a loaded :class:`~record.config.Study`.
        arm: the arm (default: the study's first traffic arm).
        scenario: scenario keys to replace in the arm's scenario (as in a study file, e.g.
            ``{"true_model": "T2"}``): another condition under the same arm and streams.
        render_mode: ``"ansi"`` (the queues as text) or None.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}  # noqa: RUF012 - Gymnasium's declaration

    def __init__(
        self,
        study: str | Path | Study = "traffic-mm-pomdp",
        arm: str | None = None,
        *,
        scenario: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode must be one of {', '.join(self.metadata['render_modes'])} or None")
        self._overrides = dict(scenario or {})
        self.study, self.arm = study_arm(study, arm, TrafficScenario, _ID, self._overrides)
        self.render_mode = render_mode
        self.observation_space, self.action_space = traffic_spaces()  # as an external controller gets them
        self._c_max = self.scenario.c_max
        self._root: int | None = None
        self.trial = -1
        self.t = 0
        self._world: TrafficWorld | None = None
        #: The controller's own random stream for this trial (what an external controller is reset with).
        self.agent_rng: np.random.Generator | None = None
        self._total = 0
        self._annotation: tuple[TrafficArbitration | None, list[list[float]] | None] = (None, None)
        self._messages: list[tuple[str, msgspec.Struct, int]] = []

    @property
    def scenario(self) -> TrafficScenario:
        """The arm's resolved scenario (the condition every trial runs under)."""
        sc = self.arm.scenario
        assert isinstance(sc, TrafficScenario)
        return sc

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - _OPTIONS)
        if unknown:
            raise EnvError(f"unknown reset option {unknown[0]!r}; options: {', '.join(sorted(_OPTIONS))}")
        if "arm" in options:
            _study, arm = study_arm(self.study, str(options["arm"]), TrafficScenario, _ID, self._overrides)
            assert isinstance(arm.scenario, TrafficScenario)
            if arm.scenario.c_max != self._c_max:
                raise EnvError(f"arm {arm.name} has c_max {arm.scenario.c_max}, this environment {self._c_max}")
            self.arm = arm
        self._root, self.trial = next_trial(seed, options, self._root, self.trial, self.study.seed)
        world_rng, agents = trial_generators(self._root, self.arm.stream_index, self.trial, 1)
        self._np_random, self.agent_rng = world_rng, agents[0]
        sc = self.scenario
        self._world = TrafficWorld(
            sc.true_transition, sc.true_observation, c_max=sc.c_max, rng=world_rng, boundary=sc.boundary, t4=sc.t4
        )
        self.t, self._total, self._messages = 0, 0, []
        self._annotation = (None, None)
        info = self._info()
        info["scenario"] = msgspec.to_builtins(sc)
        return np.zeros(2, dtype=np.int64), info

    def annotate(
        self, *, arbitration: TrafficArbitration | None = None, beliefs: list[list[float]] | None = None
    ) -> None:
        """A multi-model controller's vote for its next action and its models' queue beliefs
        before it (recorded with the step, as ``/arbitration``)."""
        self._annotation = (arbitration, beliefs)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        world = self._world
        if world is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        sc = self.scenario
        if self.t >= sc.steps:
            raise gymnasium.error.ResetNeeded(f"trial {self.trial} has run its {sc.steps} steps: call reset()")
        if not (isinstance(action, int | np.integer) and 0 <= action <= 1) and not self.action_space.contains(action):
            raise EnvError(f"action {action!r} is not in Discrete(2) (0 opens north-south, 1 east-west)")
        light, m, n = world.light, world.m, world.n
        reward, (o_ns, o_ew) = world.step(int(action))
        step = TrafficStep(
            step=self.t, light=light, m=m, n=n, action=int(action), observation=[o_ns, o_ew], reward=reward
        )
        arbitration, beliefs = self._annotation
        self._annotation = (None, None)
        self._messages.append(("/traffic/step", step, self.t))
        if arbitration is not None:
            models = list(getattr(sc.policy, "models", []))
            vote = arbitration_message(self.t, 0, models, arbitration, beliefs=beliefs)
            self._messages.append(("/arbitration", vote, self.t))
        self._total += reward
        self.t += 1
        return np.array([o_ns, o_ew], dtype=np.int64), float(reward), False, self.t >= sc.steps, self._info()

    def render(self) -> str | None:
        if self.render_mode != "ansi" or self._world is None:
            return None
        w = self._world
        open_ = "north-south" if w.light == 0 else "east-west"
        return f"step {self.t}/{self.scenario.steps}  light: {open_} open  queues m={w.m} n={w.n} (c_max {w.c_max})\n"

    # -- what an episode records (envs.RecordEpisodes) ---------------------------------------
    def episode_header(self) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
        """The study, arm, ``episode`` record and attachments of the trial that ``reset`` began."""
        return study_episode_header(self.study, self.arm, self._root, self.trial, self._world is not None)

    def trial_messages(self) -> list[tuple[str, msgspec.Struct, int]]:
        """Every message of the trial so far, in file order, as ``groundhog record`` writes them."""
        return self._messages

    def trial_complete(self) -> bool:
        """Whether the trial has run every step its study gives it."""
        return self._world is not None and self.t >= self.scenario.steps

    def episode_summary(self) -> EpisodeSummary:
        """The summary of the finished trial."""
        return traffic_summary(self.scenario.steps, self._total)

    def _info(self) -> dict[str, Any]:
        w = self._world
        assert w is not None
        return {
            "study": self.study.name,
            "arm": self.arm.name,
            "trial": self.trial,
            "seed": self._root,
            "step": self.t,
            "light": w.light,
            "m": w.m,
            "n": w.n,
        }
