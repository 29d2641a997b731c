"""Solved MDP and POMDP policies, cached on disk and keyed by a hash of the model and solver settings.

What is *built* from a policy (a decision-maker in its lookup form) is kept per process by
:class:`record.run.resources.Resources`, not here.

Solving one 5x5 model takes well under a second, so nothing solved is committed: the first trial
that needs a policy solves it, and every later one (in any process) loads it from
``$GROUNDHOG_CACHE/policies/<key>.npz`` (default ``~/.cache/groundhog``).

The cache is addressed by what was solved and checked before it is used. The key is a hash of
the model's facts and every solver setting; the file is a plain numpy archive (read with
``allow_pickle=False``) whose ``manifest`` entry records the file format, the key and the full
settings it was solved for, the solver's version and the sha256 of its arrays. Each file is sealed
with this user's key (:mod:`record.seal`, ``<key>.npz.seal``): a file the user did not write is
solved again, because no check of a stored solution pins it down — value iteration stops loosely,
so an action moved among near-tied values, its Q and V adjusted to match, passes every check
below. A sealed file is used only if all of these match and its values pass a check against the
model (:func:`policies.fullmap.check_solution`: the MDP policy and values are one Bellman backup
from consistent; :func:`policies.pomdp.check_perseus_policy`: α-vectors within the model's value
bounds) — the second line, for a damaged file of the user's own. Anything else — an unsealed,
truncated or garbage file, another key's file, changed values, an older solver, an archive larger
than a policy of its model or with a nested manifest — is reported as a
:class:`~record.errors.PolicyCacheWarning` and solved again, and the new solution replaces the file.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import stat
import warnings
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

import numpy as np

from policies.errors import ModelError
from policies.fullmap import (
    FullMapKnowledge,
    FullMapMDP,
    Solution,
    check_solution,
    policy_iteration,
    value_iteration,
)
from policies.pomdp import POMDP, AlphaVectorPolicy, check_perseus_policy, sample_beliefs, solve_perseus
from policies.traffic import traffic_pomdp

from ..errors import PolicyCacheWarning
from ..replacing import replacing
from ..seal import is_sealed, seal_file
from ..user_cache import default_cache_dir
from ..version import __version__

__all__ = ["PolicyCache", "default_cache_dir"]

_MODEL_VERSION = "fullmap-mdp/1"
_TRAFFIC_VERSION = "traffic-pomdp/1"
#: The layout of a cache file; files of another format are solved again.
_FORMAT = "groundhog-policy-cache/2"
#: Bumped when a solver's result for the same settings changes; older files are solved again.
SOLVER_VERSIONS = {"value-iteration": "1", "policy-iteration": "1", "perseus": "1"}


def _digest(arrays: Mapping[str, np.ndarray]) -> str:
    """sha256 over every array's name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(json.dumps([name, a.dtype.str, list(a.shape)]).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _key(spec: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:32]


#: The largest manifest read (a policy's manifest is a few hundred bytes).
_MAX_MANIFEST_BYTES = 1 << 16
#: Room for the ``.npy`` headers and zip records around a policy's arrays.
_ARCHIVE_SLACK = 1 << 16


def _read(
    path: Path, key: str, spec: Mapping[str, Any], names: tuple[str, ...], budget: int
) -> tuple[dict[str, np.ndarray] | None, str]:
    """The arrays of a cache file, or None and why it cannot be used ('' when there is no file).

    Nothing of a file is parsed unless this user sealed it (:mod:`record.seal`); then the archive
    must hold exactly the manifest and ``names``, their arrays at most ``budget`` bytes (what a
    policy of this model can take: a small file cannot inflate into gigabytes), the manifest a
    bounded flat JSON object.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    except FileNotFoundError:
        return None, ""
    except OSError as e:
        return None, f"unreadable ({e.strerror or e})"
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            return None, "not a regular file"
        if st.st_size > budget + _MAX_MANIFEST_BYTES + _ARCHIVE_SLACK:
            return None, f"{st.st_size:,} bytes, more than a policy of this model takes"
        data = f.read()
    if not zipfile.is_zipfile(io.BytesIO(data)):
        return None, "not a numpy archive"
    if not is_sealed(path, data):
        return None, (
            "not sealed by this user (written elsewhere, or before policies were sealed): "
            "no check of its values can prove it is what the solver computes"
        )
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            members = {i.filename: i.file_size for i in archive.infolist()}
            wanted = {f"{n}.npy" for n in ("manifest", *names)}
            if set(members) != wanted:
                return None, f"members {sorted(members)}, expected {sorted(wanted)}"
            if members["manifest.npy"] > _MAX_MANIFEST_BYTES:
                return None, f"a manifest of {members['manifest.npy']:,} bytes"
            declared = sum(_declared_bytes(archive, name) for name in wanted - {"manifest.npy"})
            if max(declared, sum(members.values()) - members["manifest.npy"]) > budget + _ARCHIVE_SLACK:
                return None, f"arrays of {declared:,} bytes, more than a policy of this model takes"
        with np.load(io.BytesIO(data), allow_pickle=False) as f:
            manifest = json.loads(str(f["manifest"][()]))
            arrays = {name: f[name] for name in names}
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as e:
        return None, f"unreadable ({type(e).__name__}: {e})"
    except RecursionError:
        return None, "a manifest nested beyond any a policy has"
    if not isinstance(manifest, dict):
        return None, "a manifest that is not a JSON object"
    solver = str(spec.get("solver"))
    for field, wanted_value in (
        ("format", _FORMAT),
        ("key", key),
        ("spec", json.loads(json.dumps(spec))),
        ("solver_version", SOLVER_VERSIONS.get(solver)),
    ):
        if manifest.get(field) != wanted_value:
            return None, f"manifest field {field!r} is {_short(manifest.get(field))}, expected {_short(wanted_value)}"
    if manifest.get("sha256") != _digest(arrays):
        return None, "its arrays do not match the sha256 in its manifest (damaged or changed)"
    return arrays, ""


def _declared_bytes(archive: zipfile.ZipFile, name: str) -> int:
    """The bytes the ``.npy`` member ``name`` declares in its header (read before any array is)."""
    with archive.open(name) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, _fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f"member {name}: .npy version {version}")
    if dtype.hasobject:
        raise ValueError(f"member {name}: pickled objects")
    return int(np.prod(shape, dtype=object)) * dtype.itemsize


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _traffic_spec(
    transition: str,
    observation: str,
    *,
    c_max: int,
    discount: float,
    boundary: str = "saturate",
    t4: str = "corrected",
    with_light: bool = False,
    solve_observations: str = "normalised",
    beliefs: int = 1000,
    solver_seed: int = 0,
    tolerance: float = 1e-6,
) -> dict[str, Any]:
    """What a traffic policy is a function of: its cache key's content."""
    return {
        "model": _TRAFFIC_VERSION,
        "transition": transition,
        "observation": observation,
        "c_max": c_max,
        "discount": discount,
        "boundary": boundary,
        "t4": t4,
        "with_light": with_light,
        "solve_observations": solve_observations,
        "solver": "perseus",
        "beliefs": beliefs,
        "solver_seed": solver_seed,
        "tolerance": tolerance,
    }


def _write(path: Path, key: str, spec: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
    """Write a cache file atomically (temporary file, then rename); warn, not fail, when it cannot be written."""
    manifest = {
        "format": _FORMAT,
        "key": key,
        "spec": spec,
        "solver_version": SOLVER_VERSIONS[str(spec["solver"])],
        "sha256": _digest(arrays),
        "written_by": f"groundhog {__version__}",
    }
    try:
        with replacing(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, manifest=np.array(json.dumps(manifest, sort_keys=True)), **arrays)  # type: ignore[arg-type]
        seal_file(path)
    except OSError as e:  # the cache only saves time: a full or read-only cache folder must not stop a run
        warnings.warn(
            f"{path}: the solved policy could not be saved ({e.strerror or e}); it is solved again "
            "next run (set GROUNDHOG_CACHE to a writable folder with space)",
            PolicyCacheWarning,
            stacklevel=3,
        )


class PolicyCache:
    """Solve-or-load for full-map MDP policies and the traffic POMDP policies.

    Args:
        root: cache directory (default :func:`default_cache_dir`).
    """

    def __init__(self, root: Path | None = None) -> None:
        self.root = Path(root) if root is not None else default_cache_dir()
        self._memory: dict[str, tuple[FullMapMDP, Solution]] = {}
        self._traffic: dict[str, AlphaVectorPolicy] = {}
        #: Called with a line of text before and after a long solve (the CLI prints it).
        self.announce: Callable[[str], None] | None = None

    def _rejected(self, path: Path, reason: str) -> None:
        if reason:
            warnings.warn(f"policy cache {path}: {reason}; solving it again", PolicyCacheWarning, stacklevel=3)

    @staticmethod
    def _mdp_spec(
        knowledge: FullMapKnowledge,
        grab_probs: tuple[float, float],
        *,
        reward_fallthrough: float,
        solver: str,
        gamma: float,
        epsilon: float,
        max_iterations: int,
    ) -> dict[str, Any]:
        facts = {k: v for k, v in asdict(knowledge).items() if not k.startswith("_")}
        # init_pos does not change the MDP; keep it out so every start cell shares a policy.
        facts.pop("init_pos", None)
        spec = {
            "model": _MODEL_VERSION,
            "knowledge": facts,
            "grab_probs": list(grab_probs),
            "reward_fallthrough": reward_fallthrough,
            "solver": solver,
            "gamma": gamma,
            "epsilon": epsilon,
            "max_iterations": max_iterations,
        }
        return json.loads(json.dumps(spec, sort_keys=True))  # tuples as lists, as the manifest holds them

    @classmethod
    def key(cls, knowledge: FullMapKnowledge, grab_probs: tuple[float, float], **settings: Any) -> str:
        """The cache key of an MDP policy: a hash of the model's facts and every solver setting."""
        return _key(cls._mdp_spec(knowledge, grab_probs, **settings))

    def solve(
        self,
        knowledge: FullMapKnowledge,
        grab_probs: tuple[float, float],
        *,
        reward_fallthrough: float = 0.0,
        solver: str = "value-iteration",
        gamma: float = 0.9,
        epsilon: float = 1.0,
        max_iterations: int = 10000,
    ) -> tuple[FullMapMDP, Solution]:
        """The MDP and its solution, from memory, disk (checked), or solved now (and stored)."""
        if solver not in ("value-iteration", "policy-iteration"):
            raise ValueError(f"unknown solver {solver!r}")
        settings = dict(solver=solver, gamma=gamma, epsilon=epsilon, max_iterations=max_iterations)
        spec = self._mdp_spec(knowledge, grab_probs, reward_fallthrough=reward_fallthrough, **settings)  # type: ignore[arg-type]
        key = _key(spec)
        hit = self._memory.get(key)
        if hit is not None:
            return hit
        mdp = FullMapMDP(knowledge, grab_probs, reward_fallthrough=reward_fallthrough)
        path = self.root / "policies" / f"{key}.npz"
        S, A = mdp.num_states, mdp.admissible().shape[1]
        arrays, reason = _read(path, key, spec, ("pi", "V", "Q", "iterations"), budget=8 * S * (A + 2) + 8)
        solution = None
        if arrays is not None:
            solution = Solution(pi=arrays["pi"], V=arrays["V"], Q=arrays["Q"], iterations=int(arrays["iterations"]))
            reason = check_solution(mdp, solution, **settings) or ""  # type: ignore[arg-type]
            if reason:
                solution, reason = None, f"values that fail the check against their model ({reason})"
        self._rejected(path, reason)
        if solution is None:
            if solver == "value-iteration":
                solution = value_iteration(mdp, gamma=gamma, epsilon=epsilon, max_iterations=max_iterations)
            else:
                solution = policy_iteration(mdp, gamma=gamma, max_iterations=max_iterations)
            _write(
                path,
                key,
                spec,
                {
                    "pi": solution.pi,
                    "V": solution.V,
                    "Q": solution.Q,
                    "iterations": np.array(solution.iterations, dtype=np.int64),
                },
            )
        self._memory[key] = (mdp, solution)
        return mdp, solution

    def traffic_policy(
        self,
        transition: str,
        observation: str,
        *,
        c_max: int,
        discount: float,
        boundary: Literal["saturate", "renormalise"] = "saturate",
        t4: Literal["corrected", "as-printed"] = "corrected",
        with_light: bool = False,
        solve_observations: Literal["normalised", "as-printed"] = "normalised",
        beliefs: int = 1000,
        solver_seed: int = 0,
        tolerance: float = 1e-6,
    ) -> tuple[POMDP, AlphaVectorPolicy]:
        """A traffic decision-maker's POMDP and its Perseus policy, from memory, disk (checked) or solved now.

        The belief set is half from random walks from the start state and half from the uniform
        belief (the policy must serve both the point start and well-mixed beliefs).
        """
        spec = _traffic_spec(
            transition,
            observation,
            c_max=c_max,
            discount=discount,
            boundary=boundary,
            t4=t4,
            with_light=with_light,
            solve_observations=solve_observations,
            beliefs=beliefs,
            solver_seed=solver_seed,
            tolerance=tolerance,
        )
        return self._traffic_policy(spec)

    def has_traffic_policy(self, transition: str, observation: str, **options: Any) -> bool:
        """Whether :meth:`traffic_policy` with these arguments would find a file to load (not
        whether the file passes its checks: loading decides that)."""
        spec = _traffic_spec(transition, observation, **options)
        key = _key(spec)
        return key in self._traffic or (self.root / "policies" / f"traffic-{key}.npz").is_file()

    def _traffic_policy(self, spec: dict[str, Any]) -> tuple[POMDP, AlphaVectorPolicy]:
        transition, observation = str(spec["transition"]), str(spec["observation"])
        c_max, discount, boundary, t4 = spec["c_max"], spec["discount"], spec["boundary"], spec["t4"]
        with_light, solve_observations = spec["with_light"], spec["solve_observations"]
        beliefs, solver_seed, tolerance = spec["beliefs"], spec["solver_seed"], spec["tolerance"]
        key = _key(spec)
        model = traffic_pomdp(
            transition,
            observation,
            c_max=c_max,
            with_light=with_light,
            boundary=boundary,
            t4=t4,
            observations=solve_observations,
            discount=discount,
        )
        hit = self._traffic.get(key)
        if hit is not None:
            return model, hit
        path = self.root / "policies" / f"traffic-{key}.npz"
        # Perseus keeps at most one vector per belief point
        budget = 8 * (beliefs + 1) * (model.n_states + 1)
        arrays, reason = _read(path, key, spec, ("vectors", "actions"), budget=budget)
        policy = None
        if arrays is not None:
            try:
                policy = AlphaVectorPolicy(arrays["vectors"], arrays["actions"])
                reason = check_perseus_policy(model, policy) or ""
            except ModelError as e:
                reason = str(e)
            if reason:
                policy, reason = None, f"values that fail the check against their model ({reason})"
        self._rejected(path, reason)
        if policy is None:
            rng = np.random.default_rng(solver_seed)
            half = max(beliefs // 2, 1)
            points = np.vstack(
                [
                    sample_beliefs(model, half, rng, start=model.start_belief()),
                    sample_beliefs(model, beliefs - half, rng, start=model.uniform_belief()),
                ]
            )
            points = np.unique(np.round(points, 12), axis=0)
            if self.announce is not None:
                self.announce(
                    f"solving the {transition}/{observation} POMDP (c_max {c_max}, Perseus, "
                    f"{len(points)} beliefs); cached for later runs"
                )
            # The stage rule the recorded traffic episodes were solved with (policies.pomdp.solve_perseus:
            # it can stop early; T3/O1 stops at 418 vectors where the sound rule goes on to 433).
            solution = solve_perseus(model, beliefs=points, tol=tolerance, seed=solver_seed, stopping="stage")
            policy = solution.policy
            if self.announce is not None:
                self.announce(f"  {len(policy)} vectors in {solution.seconds:.1f} s")
            _write(path, key, spec, {"vectors": policy.vectors, "actions": policy.actions})
        self._traffic[key] = policy
        return model, policy
