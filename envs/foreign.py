"""Any Gymnasium environment, seen by the recorder: the trace of its episodes as Groundhog episodes
of the generic ``gymnasium`` world.

:class:`ForeignTrace` stands where a Groundhog environment would tell the recorder its trial
(:class:`~envs.recorder.RecordableEnv`): it watches the loop's ``reset`` and ``step`` calls and
writes each step as ``/gym/step`` — the observation the step began from, the action, the reward
and the two ends — with the spaces in ``gym.json`` (Box, Discrete, MultiDiscrete, MultiBinary,
Dict/Tuple of them). The episodes are of a study and arm you name; their scenario records the
environment's id and scalar constructor arguments. They come from a loop Groundhog did not run, so
they carry the provenance of an import (``source = "gym-loop:<env id>"``, and the ``import.json``
note of the seed the loop reset with): they validate, list, convert and analyse like every other
episode, and ``replay verify`` says it cannot re-simulate them.
"""

from __future__ import annotations

import re
from typing import Any

import msgspec

from record.config import ExternalPolicy, GymnasiumScenario, Study
from record.config.scenario import policy_name, scenario_sha256, scenario_toml
from record.episode.gym_spaces import SpaceError, describe, encode
from record.episode.schema import EPISODE_FORMAT, EpisodeInfo, EpisodeSummary, GymStep
from record.episode.summary import summary_of_return
from record.version import CODE_VERSION
from record.worlds.gym_env import gym_note_for

from .errors import EnvError

__all__ = ["ForeignTrace"]

_ENV_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_./-]{0,127}")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class _NamedStudy:
    """What the recorder asks of a study: its name and seed (a foreign loop's study is only a name)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.seed = 0


class ForeignTrace:
    """The recorder's view of a foreign environment's episodes (see the module).

    Args:
        env: the environment (its spaces and spec are read once).
        study, arm: the names its episodes are filed under (``OUT/<study>/episodes/<arm>/``).
        max_steps: the most steps of an episode (default: the env's own time limit, else 100,000);
            an episode still running then is recorded as truncated there.
    """

    def __init__(self, env: Any, study: str, arm: str, max_steps: int | None = None) -> None:
        for what, name in (("study", study), ("arm", arm)):
            if not isinstance(name, str) or not _NAME.fullmatch(name):
                raise EnvError(f"{what} must be 1-64 letters, digits, '.', '_' or '-', got {name!r}")
        self.obs_space, self.act_space = env.observation_space, env.action_space
        try:
            describe(self.obs_space), describe(self.act_space)
        except SpaceError as exc:
            raise EnvError(str(exc)) from None
        spec = env.spec
        env_id = spec.id if spec is not None and _ENV_ID.fullmatch(str(spec.id)) else "unknown-v0"
        kwargs = {
            k: v
            for k, v in (spec.kwargs.items() if spec is not None else ())
            if isinstance(v, bool | int | float | str)
        }
        limit = spec.max_episode_steps if spec is not None else None
        steps = max_steps or limit or 100_000
        self.scenario = GymnasiumScenario(env_id=env_id, kwargs=kwargs, steps=steps, policy=ExternalPolicy(name=arm))
        self.text = scenario_toml(self.scenario)
        self.study: Study = _NamedStudy(study)  # type: ignore[assignment]
        self.arm = arm
        self._note = gym_note_for(self.scenario, self.obs_space, self.act_space, limit)
        self.trial = -1
        self._seed: int | None = None
        self._obs: Any = None
        self._steps: list[GymStep] = []
        self._total = 0.0
        self._ended = False

    def begin(self, trial: int, seed: int | None, obs: Any) -> None:
        """A ``reset`` began trial ``trial`` (seeded with ``seed``) at observation ``obs``."""
        self.trial, self._seed, self._obs = trial, seed, obs
        self._steps, self._total, self._ended = [], 0.0, False

    def record(self, action: Any, obs: Any, reward: Any, terminated: bool, truncated: bool) -> None:
        """A ``step`` took ``action`` and returned these."""
        t = len(self._steps)
        truncated = bool(truncated) or t + 1 >= self.scenario.steps
        self._steps.append(
            GymStep(
                step=t,
                observation=encode(self.obs_space, self._obs),
                action=encode(self.act_space, action),
                reward=float(reward),
                terminated=bool(terminated),
                truncated=truncated,
            )
        )
        self._total += float(reward)
        self._obs = obs
        self._ended = bool(terminated) or truncated

    # -- the recorder's protocol (envs.recorder.RecordableEnv) --------------------------------
    def episode_header(self) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
        source = f"gym-loop:{self.scenario.env_id}"
        info = EpisodeInfo(
            format=EPISODE_FORMAT,
            episode_id=f"{self.study.name}/{self.arm}/{self.trial:06d}",
            study=self.study.name,
            arm=self.arm,
            group=self.arm,
            column=self.arm,
            world="gymnasium",
            policy=policy_name(self.scenario),
            true_model="",
            trial=self.trial,
            seed_entropy=self._seed if self._seed is not None and self._seed >= 0 else 0,
            spawn_key=[0, self.trial],
            steps=self.scenario.steps,
            agents=1,
            code_version=CODE_VERSION,
            scenario_sha256=scenario_sha256(self.text),
            content="full",
            source=source,
        )
        note = {"source": source, "kind": "agent loop", "reset_seed": self._seed}
        attachments = {
            "scenario.toml": ("application/toml", self.text.encode()),
            "gym.json": ("application/json", self._note),
            "import.json": ("application/json", msgspec.json.encode(note)),
        }
        return self.study.name, self.arm, info, attachments

    def trial_messages(self) -> list[tuple[str, msgspec.Struct, int]]:
        return [("/gym/step", step, step.step) for step in self._steps]

    def trial_complete(self) -> bool:
        return self._ended

    def episode_summary(self) -> EpisodeSummary:
        return summary_of_return(len(self._steps), self._total)
