"""Groundhog's worlds as Gymnasium environments, and a recorder for any agent loop.

Importing this package registers the environments under the ``groundhog`` namespace (string entry
points, so ``EnvSpec.to_json()`` works)::

    import gymnasium
    import envs  # registers groundhog/Forage-v0, groundhog/TrafficSignal-v0, groundhog/Swarm-v0
    from envs import BundledAgent, RecordEpisodes

    env = RecordEpisodes(gymnasium.make("groundhog/Forage-v0", study="single-fsm-vs-mdp", arm="mdp-T2"), "out")
    obs, info = env.reset(seed=0)
    agent = BundledAgent(env)          # or any policy of your own: obs -> action
    agent.reset()
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(agent.act(obs))
        done = terminated or truncated
    env.close()                        # out/single-fsm-vs-mdp/episodes/mdp-T2/trial-000000.mcap

``gymnasium.make("envs:groundhog/Forage-v0")`` imports the package itself. The swarm worlds are a
PettingZoo environments with Groundhog Day's virtual agents: turn-based, :class:`SwarmAECEnv`
(``envs.swarm.env(...)``, the world's own order, in which :class:`BundledSwarm` makes the trials of
``groundhog record``), and parallel, :class:`SwarmParallelEnv` (``envs.swarm.parallel_env(...)``);
:class:`RecordAECEpisodes` and :class:`RecordParallelEpisodes` record them. See docs/envs.md.
"""

from __future__ import annotations

import gymnasium

from .bundled import BundledAgent, BundledSwarm
from .errors import EnvError
from .forage import ForageEnv, observation_of
from .recorder import RecordableEnv, RecordEpisodes
from .swarm import RecordAECEpisodes, RecordParallelEpisodes, SwarmAECEnv, SwarmJointEnv, SwarmParallelEnv
from .traffic import TrafficSignalEnv

__all__ = [
    "ENV_IDS",
    "BundledAgent",
    "BundledSwarm",
    "EnvError",
    "ForageEnv",
    "RecordAECEpisodes",
    "RecordEpisodes",
    "RecordParallelEpisodes",
    "RecordableEnv",
    "SwarmAECEnv",
    "SwarmJointEnv",
    "SwarmParallelEnv",
    "TrafficSignalEnv",
    "observation_of",
]

#: Every environment this package registers: id → entry point.
ENV_IDS = {
    "groundhog/Forage-v0": "envs.forage:ForageEnv",
    "groundhog/TrafficSignal-v0": "envs.traffic:TrafficSignalEnv",
    "groundhog/Swarm-v0": "envs.swarm.joint:SwarmJointEnv",
}

for _id, _entry in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=_entry, disable_env_checker=False)
