"""A forgery corpus: CRC-valid episodes whose content lies. ``datasets validate`` rejects every
one with a one-line reason, the catalog lists it invalid, and the honest copies pass."""

from __future__ import annotations

import shutil
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec
import pytest
from mcap.reader import make_reader

from analyze.datasets.catalog import ls
from record.config import load_study
from record.episode import StudyLayout, check_episode, read_episode, verdict
from record.errors import EpisodeError
from record.run import RunOptions, record_study
from tests.conftest import STUDIES
from tests.support.forgery import at_step, forge, replace
from tests.support.studies import small_study

NS = 1_000_000_000
Forgery = dict[str, Any]


def _agents(field: str, change: Callable[[Any], Any], agent: int = 0) -> Callable[[dict], dict]:
    def edit(msg: dict) -> dict:
        msg["agents"][agent][field] = change(msg["agents"][agent][field])
        return msg

    return edit


def _set(field: str, value: Any) -> Callable[[dict], dict]:
    def edit(msg: dict) -> dict:
        msg[field] = value
        return msg

    return edit


def _summary_agent(k: int, **changes: Any) -> Callable[[Any], Any]:
    def edit(s: Any) -> Any:
        agents = list(s.agents)
        agents[k] = replace(
            agents[k], **{f: (v(getattr(agents[k], f)) if callable(v) else v) for f, v in changes.items()}
        )
        return replace(s, agents=agents)

    return edit


def _drop(topic: str, step: int, nth: int = 0) -> Callable[[str, int, bytes], bytes | None]:
    seen = {"n": 0}

    def edit(t: str, log_time: int, data: bytes) -> bytes | None:
        if t == topic and log_time == step * NS:
            seen["n"] += 1
            if seen["n"] - 1 == nth:
                return None
        return data

    return edit


def _first_event(ep, kind: str, *, success: bool | None = None) -> tuple[int, int] | None:
    """(log time, index among that step's events) of the first event of ``kind`` (and ``success``)."""
    counts: dict[int, int] = {}
    for m in ep.raw:
        if m.topic == "/events":
            e = msgspec.json.decode(m.data)
            k = counts.get(m.log_time, 0)
            counts[m.log_time] = k + 1
            if e["kind"] == kind and (success is None or e.get("success") == success):
                return m.log_time, k
    return None


def _event_edit(log_time: int, nth: int, change: Callable[[dict], dict | None]):
    seen = {"n": 0}

    def edit(t: str, lt: int, data: bytes) -> bytes | None:
        if t == "/events" and lt == log_time:
            seen["n"] += 1
            if seen["n"] - 1 == nth:
                out = change(msgspec.json.decode(data))
                return None if out is None else msgspec.json.encode(out)
        return data

    return edit


def _info(**changes: Any) -> Forgery:
    return {"info": lambda i: replace(i, **{k: (v(i) if callable(v) else v) for k, v in changes.items()})}


def _attachment(name: str, change: Callable[[bytes], bytes]) -> Forgery:
    return {"attachments": lambda n, d: change(d) if n == name else d}


def _relabelled(trial: int) -> Forgery:
    """The episode claims to be another trial, consistently everywhere a name or id says so."""
    return _info(
        trial=trial,
        episode_id=lambda i: f"{i.study}/{i.arm}/{trial:06d}",
        spawn_key=lambda i: [*i.spawn_key[:-1], trial],
    )


def _identity(ep) -> dict[str, Forgery]:
    step_topic = "/traffic/step" if ep.info.world == "traffic" else "/step"
    return {
        "episode_id": _info(episode_id=lambda i: i.episode_id[:-1] + "9"),
        "trial": _info(trial=lambda i: i.trial + 1),
        "arm": _info(arm=lambda i: i.arm + "x", episode_id=lambda i: f"{i.study}/{i.arm}x/{i.trial:06d}"),
        "group": _info(group=lambda i: i.group + "x"),
        "study": _info(study=lambda i: i.study + "x"),
        "spawn_key": _info(spawn_key=lambda i: [*i.spawn_key[:-1], i.spawn_key[-1] + 1]),
        "scenario_sha256": _info(scenario_sha256="0" * 64),
        "scenario-text": _attachment("scenario.toml", lambda d: d + b"\n# edited\n"),
        "scenario-value": _attachment("scenario.toml", lambda d: d.replace(b"steps = ", b"steps = 1", 1)),
        "steps": _info(steps=lambda i: i.steps - 1),
        "agents": _info(agents=lambda i: i.agents + 1),
        "content": _info(content="summary-only"),
        "zero-crc": {"zero_crc": True, "payload": at_step(step_topic, 3, _set("step", 3))},
    }


def _foraging(ep, battery_size: int, width: int) -> dict[str, Forgery]:
    last = ep.info.steps - 1
    n = len(ep.summary.agents)
    out: dict[str, Forgery] = {
        "U_total": {"summary": lambda s: replace(s, U_total=s.U_total + 1)},
        "U_total-99763": {"summary": lambda s: replace(s, U_total=99763.0)},
        "U": {"summary": _summary_agent(0, U=lambda u: u + 1)},
        "U-last-agent": {"summary": _summary_agent(n - 1, U=lambda u: u - 5)},
        "food_delivered_total": {"summary": lambda s: replace(s, food_delivered_total=s.food_delivered_total + 1)},
        "food_delivered": {"summary": _summary_agent(0, food_delivered=lambda v: v + 1)},
        "failed_grabs": {"summary": _summary_agent(0, failed_grabs=lambda v: v + 1)},
        "distance": {"summary": _summary_agent(0, distance=lambda v: v + 1)},
        "home_visits": {"summary": _summary_agent(0, home_visits=lambda v: v + 1)},
        "battery_died": {"summary": _summary_agent(0, battery_died=lambda v: not v)},
        "final_x-null": {"summary": _summary_agent(0, final_x=None)},
        "steps_run": {"summary": lambda s: replace(s, steps_run=s.steps_run - 1)},
        "summary-agent-id": {"summary": _summary_agent(0, id=lambda v: v + 100)},
        "reward-early": {"payload": at_step("/step", 5, _agents("reward", lambda r: r + 1))},
        "reward-late": {"payload": at_step("/step", last - 1, _agents("reward", lambda r: r - 3))},
        "reward-last-agent": {"payload": at_step("/step", last, _agents("reward", lambda r: r + 10, n - 1))},
        "x-jump": {"payload": at_step("/step", 10, _agents("x", lambda x: x + 2 if x + 2 < width else x - 2))},
        "x-off-map": {"payload": at_step("/step", 10, _agents("x", lambda x: width))},
        "x-negative": {"payload": at_step("/step", 10, _agents("x", lambda x: -1))},
        "battery-too-big": {"payload": at_step("/step", 7, _agents("battery", lambda b: battery_size))},
        "battery-negative": {"payload": at_step("/step", 7, _agents("battery", lambda b: -1))},
        "heading-9": {"payload": at_step("/step", 4, _agents("heading", lambda h: 9))},
        "action-11": {"payload": at_step("/step", 4, _agents("action", lambda a: 11))},
        "action-unrecorded": {"payload": at_step("/step", 4, _agents("action", lambda a: -1))},
        "step-number": {"payload": at_step("/step", 6, _set("step", 7))},
        "step-dropped": {"payload": _drop("/step", 6)},
        "agent-id": {"payload": at_step("/step", 6, _agents("id", lambda i: i + 50))},
        "has_food-type": {"payload": at_step("/step", 6, _agents("has_food", lambda h: 1))},
        "unknown-field": {"payload": at_step("/step", 6, lambda m: {**m, "extra": 1})},
    }
    grab = _first_event(ep, "grab")
    if grab is not None:
        t, k = grab
        out["grab-moved"] = {"payload": _event_edit(t, k, lambda e: {**e, "step": e["step"] + 1})}
        out["grab-cell"] = {"payload": _event_edit(t, k, lambda e: {**e, "x": (e["x"] + 1) % width})}
        out["grab-dropped"] = {"payload": _event_edit(t, k, lambda e: None)}
        out["grab-agent"] = {"payload": _event_edit(t, k, lambda e: {**e, "agent": e["agent"] + 100})}
    delivery = _first_event(ep, "delivery")
    if delivery is not None:
        t, k = delivery
        out["delivery-dropped"] = {"payload": _event_edit(t, k, lambda e: None)}
        out["delivery-cell"] = {"payload": _event_edit(t, k, lambda e: {**e, "y": (e["y"] + 1) % width})}
    return out


def _queue_jump(m: dict) -> dict:
    """Two more cars (mod 3) north–south than the step before allows, the reward kept consistent."""
    queue = (m["m"] + 2) % 3
    return {**m, "m": queue, "reward": -(queue + m["n"])}


def _every(field: str, value: Any) -> Callable[[dict], dict]:
    return lambda m: {**m, field: [value] * len(m[field])}


def _traffic(ep) -> dict[str, Forgery]:
    last = ep.info.steps - 1
    out: dict[str, Forgery] = {
        "U_total": {"summary": lambda s: replace(s, U_total=s.U_total + 1)},
        "U": {"summary": _summary_agent(0, U=lambda u: u - 1)},
        "steps_run": {"summary": lambda s: replace(s, steps_run=s.steps_run + 1)},
        "reward": {"payload": at_step("/traffic/step", 9, lambda m: {**m, "reward": m["reward"] - 1})},
        "reward-positive": {"payload": at_step("/traffic/step", 9, lambda m: {**m, "reward": 3})},
        "m-over-c_max": {"payload": at_step("/traffic/step", last, lambda m: {**m, "m": 3, "reward": -(3 + m["n"])})},
        "m-jump": {"payload": at_step("/traffic/step", 20, _queue_jump)},
        "light": {"payload": at_step("/traffic/step", 30, lambda m: {**m, "light": 1 - m["light"]})},
        "action-2": {"payload": at_step("/traffic/step", 30, lambda m: {**m, "action": 2})},
        "observation-3": {"payload": at_step("/traffic/step", 30, lambda m: {**m, "observation": [3, 0]})},
        "observation-three": {"payload": at_step("/traffic/step", 30, lambda m: {**m, "observation": [0, 0, 0]})},
        "step-dropped": {"payload": _drop("/traffic/step", 40)},
        "step-number": {"payload": at_step("/traffic/step", 40, lambda m: {**m, "step": 41})},
    }
    if "/arbitration" in ep.topics:
        out["weight-over-1"] = {"payload": at_step("/arbitration", 10, _every("weights", 1.5))}
        out["chosen-11"] = {"payload": at_step("/arbitration", 10, _set("chosen", 11))}
        out["vote-negative"] = {"payload": at_step("/arbitration", 10, _every("votes", -1))}
    return out


def _map_edit(ep, change: Callable[[list[list[str]], Any], None]) -> Forgery:
    """``map.txt`` rewritten by ``change(rows, ep)`` (rows top first, as the file has them)."""

    def edit(name: str, data: bytes) -> bytes:
        if name != "map.txt":
            return data
        lines = data.decode().splitlines()
        grid = [list(line) for line in lines if line and not line.startswith(";")]
        change(grid, ep)
        return ("\n".join("".join(r) for r in grid) + "\n").encode()

    return {"attachments": edit}


def _obstacle_under_robot(grid: list[list[str]], ep) -> None:
    a = ep.steps()[5].agents[0]
    grid[len(grid) - 1 - a.y][a.x] = "#"


def _no_food(grid: list[list[str]], ep) -> None:
    for row in grid:
        for k, c in enumerate(row):
            if c.isdigit():
                row[k] = "."


def _food_added(grid: list[list[str]], ep) -> None:
    """One more food item on a free cell no agent ever visits (nothing in the steps contradicts it)."""
    visited = {(a.x, a.y) for s in ep.steps() for a in s.agents}
    for y in range(len(grid)):
        for x, c in enumerate(grid[len(grid) - 1 - y]):
            if c == "." and (x, y) not in visited:
                grid[len(grid) - 1 - y][x] = "1"
                return


def _loosened(name: str, data: bytes) -> bytes:
    """The embedded schema with every bound removed (a reader checking against it accepts more)."""
    import json

    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in ("minimum", "maximum")}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    return json.dumps(strip(json.loads(data))).encode() if name.startswith("groundhog.") else data


def _note(source: str, kind: str | None = None) -> tuple[tuple[str, str, bytes], ...]:
    body = {"source": source, **({"kind": kind} if kind else {})}
    return (("import.json", "application/json", msgspec.json.encode(body)),)


def _claims(ep) -> dict[str, Forgery]:
    """Claims that would switch a check off: imported, summary-only, real; metadata that contradicts
    the scenario; a second scenario, a loosened schema, publish times off the log times."""
    step_topic = "/traffic/step" if ep.info.world == "traffic" else "/step"
    boost = {"summary": lambda s: replace(s, U_total=(s.U_total or 0) + 1000.0)}
    bag = "ros2-bag:run.mcap sha256:" + "0" * 64
    out: dict[str, Forgery] = {
        "imported": {**_info(source=bag), **boost},
        "imported-with-note": {**_info(source=bag), "extra_attachments": _note(bag), **boost},
        "states-only": {**_info(content="states-only"), **boost},
        "real": {**_info(world="foraging-real"), **boost},
        "policy": _info(policy="mdp/T2"),
        "true_model": _info(true_model="T9"),
        "second-scenario": {"extra_attachments": (("scenario.toml", "application/toml", b"world = 'traffic'\n"),)},
        "foreign-attachment": {"extra_attachments": (("notes.txt", "text/plain", b"U was 1000"),)},
        "schema-loosened": {"schemas": _loosened},
        "publish-time": {"publish_offset": 1},
        "summary-only": {
            **_info(content="summary-only"),
            "payload": lambda t, lt, d: None if t == step_topic else d,
            **boost,
        },
    }
    return out


def _summary_final(k: int, **changes: Any) -> Forgery:
    return {"summary": _summary_agent(k, **changes), "resummarize": True}


def _consistent(payload) -> Forgery:
    """A payload change with the summary made again from the changed messages (a careful forger)."""
    return {"payload": payload, "resummarize": True}


def _rules(ep, width: int) -> dict[str, Forgery]:
    """Contradictions only the world's rules expose, every other record kept consistent with them."""
    out: dict[str, Forgery] = {
        "final-x": _summary_final(0, final_x=lambda v: v + 1 if v + 1 < width else v - 1),
        "final-battery": _summary_final(0, final_battery=lambda v: v - 1 if v > 1 else v + 1),
        "final-has_food": _summary_final(0, final_has_food=lambda v: not v),
        "has_food-flip": _consistent(at_step("/step", 10, _agents("has_food", lambda h: not h))),
        "battery-edit": _consistent(at_step("/step", 12, _agents("battery", lambda b: b - 1 if b > 1 else b + 1))),
        "cell-edit": _consistent(at_step("/step", 12, _agents("y", lambda y: y + 1 if y + 1 < width else y - 1))),
        "start-cell": _consistent(at_step("/step", 0, _agents("x", lambda x: x + 1 if x + 1 < width else x - 1))),
        "obstacle-under-robot": _map_edit(ep, _obstacle_under_robot),
        "food-removed": _map_edit(ep, _no_food),
        "food-added": _map_edit(ep, _food_added),
    }
    grab = _first_event(ep, "grab", success=True)
    if grab is not None:
        t, k = grab
        out["grab-flipped"] = _consistent(_event_edit(t, k, lambda e: {**e, "success": False}))
        died = lambda e: {"kind": "battery_died", "step": e["step"], "agent": e["agent"], "x": e["x"], "y": e["y"]}  # noqa: E731
        out["died-at-grab"] = _consistent(_event_edit(t, k, died))
    return out


def _virtual(ep) -> dict[str, Forgery]:
    """A replayed agent that is no recording: off the map; recorded as acting."""
    n = ep.info.agents
    return {
        "virtual-x-999": {"payload": at_step("/step", 7, _agents("x", lambda x: 999, n))},
        "virtual-task": {"payload": at_step("/step", 7, _agents("task", lambda t: "SEARCH", n))},
        "virtual-reward": {"payload": at_step("/step", 7, _agents("reward", lambda r: 5, n))},
    }


def _votes(ep) -> dict[str, Forgery]:
    if "/arbitration" not in ep.topics:
        return {}
    first = next(m for m in ep.raw if m.topic == "/arbitration")
    step = first.log_time // NS
    other = lambda m: {**m, "chosen": (m["chosen"] + 1) % (2 if ep.info.world == "traffic" else 9)}  # noqa: E731
    return {"arbitration-chosen": {"payload": at_step("/arbitration", step, other)}}


#: Forgeries validation accepts by design — what they change is not in the file's content to
#: contradict — and that replay verify refuses or catches.
ACCEPTED_BY_VALIDATE = ("summary-only-npz", "virtual-jump")


def _accepted(ep) -> dict[str, Forgery]:
    out: dict[str, Forgery] = {}
    step_topic = "/traffic/step" if ep.info.world == "traffic" else "/step"
    npz = "legacy-npz:results.npz sha256:" + "0" * 64
    out["summary-only-npz"] = {
        **_info(content="summary-only", source=npz, policy="legacy"),
        "extra_attachments": _note(npz, "results"),
        "payload": lambda t, lt, d: None if t in (step_topic, "/events", "/arbitration") else d,
        "summary": lambda s: replace(s, U_total=(s.U_total or 0) + 1000.0),
    }
    return out


def _traffic_counts() -> dict[str, Forgery]:
    return {"foraging-counts": {"summary": _summary_agent(0, food_delivered=3)}}


def _zero_crcs(path: Path) -> None:
    data = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        for index in make_reader(f).get_summary().chunk_indexes:
            struct.pack_into("<I", data, index.chunk_start_offset + 9 + 24, 0)
    path.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def bases(tmp_path_factory) -> list[tuple[Path, int, int]]:
    """(episode, battery_size, map width) of each base, over all four worlds: a swarm arm and its
    baseline, a single robot (FSM) and a multi-model MDP robot (it votes), a Groundhog Day arm
    (with replayed agents), and two traffic controllers."""
    out = tmp_path_factory.mktemp("bases")
    found = []
    for name, arms in (
        ("swarm-map-d.toml", ["ate-d", "baseline-d"]),
        ("single-fsm-vs-mdp.toml", ["fsm-T0"]),
        ("single-mmmdp-voting.toml", None),
        ("gd-individual.toml", None),
    ):
        study = load_study(STUDIES / name)
        if arms is None:  # the first arm that votes, or that replays
            pick = next(
                a
                for a in study.arms
                if "mm-mdp" in a.group
                or a.group.startswith("wmv")
                or getattr(a.scenario, "replay_mode", "none") != "none"
            )
            arms = [pick.name]
        record_study(study, out=out, trials=1, arms=arms, run=RunOptions(workers=1, progress=False))
        for arm in arms:
            a = study.arm(arm)
            found.append((StudyLayout.of(out, study.name).episode(arm, 0), a.scenario.battery_size, a.grid.width))
    traffic = load_study(small_study(tmp_path_factory.mktemp("traffic")))
    record_study(traffic, out=out, trials=1, arms=["wmv-T1O0", "fsm-T1O0"], run=RunOptions(workers=1, progress=False))
    for arm in ("wmv-T1O0", "fsm-T1O0"):
        found.append((StudyLayout.of(out, traffic.name).episode(arm, 0), 0, 0))
    return found


def _corpus(bases) -> list[tuple[str, Path, Forgery]]:
    corpus = []
    for path, battery_size, width in bases:
        ep = read_episode(path)
        kinds = {**_identity(ep), **_claims(ep), **_votes(ep), **_accepted(ep)}
        if ep.info.world == "traffic":
            kinds.update({**_traffic(ep), **_traffic_counts()})
        else:
            kinds.update({**_foraging(ep, battery_size, width), **_rules(ep, width)})
            if ep.info.replayed:
                kinds.update(_virtual(ep))
                n = ep.info.agents
                jump = _agents("x", lambda x, w=width: x + 5 if x + 5 < w else x - 5, n)
                kinds["virtual-jump"] = {"payload": at_step("/step", 9, jump)}
        corpus += [(f"{ep.info.arm}-{name}", path, forgery) for name, forgery in kinds.items()]
    return corpus


def _place(root: Path, src: Path, forgery: Forgery) -> Path:
    """Forge ``src`` and file it where its forged records say it belongs (``<study>/episodes/<arm>/
    trial-NNNNNN.mcap`` under ``root``), as a forger would, so that only its content can give it away."""
    tmp = forge(src, root / "forging.mcap", **{k: v for k, v in forgery.items() if k != "zero_crc"})
    if forgery.get("zero_crc"):
        _zero_crcs(tmp)
    with open(tmp, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}["episode"]
    dst = root / meta["study"] / "episodes" / meta["arm"] / f"trial-{int(meta['trial']):06d}.mcap"
    dst.parent.mkdir(parents=True, exist_ok=True)
    return tmp.rename(dst)


def _verify_in_place(src: Path, forgery: Forgery, tmp: Path) -> bool:
    """Whether ``replay verify`` passes the forged copy of ``src`` put in place of it in a copy of
    its dataset (so a Groundhog Day episode finds the episodes it replays)."""
    from replay.errors import ReplayError
    from replay.verify import verify_episode

    study_root = src.parents[2]
    copy = tmp / study_root.name
    shutil.copytree(study_root, copy)
    target = copy / src.relative_to(study_root)
    forge(src, target, **{k: v for k, v in forgery.items() if k != "zero_crc"})
    try:
        return verify_episode(target).ok
    except ReplayError:
        return False  # refused: nothing proves it


@pytest.mark.slow  # the whole corpus; the next test checks a third of it in the quick loop
def test_every_forgery_is_rejected_and_the_honest_copies_pass(bases, tmp_path):
    corpus = _corpus(bases)
    assert len(corpus) >= 300, len(corpus)
    worlds = {read_episode(src).info.world for _n, src, _f in corpus}
    assert worlds == {"foraging-fullmap", "foraging-swarm", "traffic"}
    assert any(read_episode(src).info.replayed for _n, src, _f in corpus)  # Groundhog Day, the fourth
    root = tmp_path / "dataset"
    passed, accepted = [], []
    for name, src, forgery in corpus:
        dst = _place(root / name, src, forgery)
        v = verdict(dst)
        fast = verdict(dst, compiled=True)  # /step read by the compiled parser: the same verdict
        assert (fast.status, fast.reason) == (v.status, v.reason), name
        if v.ok:
            (accepted if name.endswith(ACCEPTED_BY_VALIDATE) else passed).append((name, src, forgery))
            continue
        assert v.reason and "\n" not in v.reason, (name, v.reason)
    assert not passed, f"forgeries that validated: {[n for n, _s, _f in passed]}"
    for name, src, forgery in accepted:  # validate cannot tell these; verify must not pass them
        assert not _verify_in_place(src, forgery, tmp_path / "verify" / name), name
    honest = tmp_path / "honest"
    for path, _b, _w in bases:
        ep = read_episode(path)
        copy = forge(path, honest / ep.info.study / "episodes" / ep.info.arm / path.name, summary_first=True)
        check_episode(copy)  # rewritten by another writer, content unchanged: valid
        check_episode(copy, compiled=True)


@pytest.mark.parametrize("stride", [pytest.param(3, marks=pytest.mark.slow), 11])
def test_analyze_uses_no_episode_validate_rejects(bases, tmp_path, stride):
    """Validate rejects a third of the corpus (every kind of base; an eleventh in the quick loop), and
    the conversion behind analyze lists as invalid every forgery validate rejects (and may refuse
    more: an episode that is not of the study's arm)."""
    from analyze.tables.conversion import convert

    corpus = _corpus(bases)
    root = tmp_path / "dataset"
    for name, src, forgery in corpus[::stride]:  # a third of the corpus in the default run, every kind of base
        dst = _place(root / name, src, forgery)
        v = verdict(dst)
        assert not v.ok or name.endswith(ACCEPTED_BY_VALIDATE), f"a forgery that validated: {name}"
        part = convert([(str(dst), dst.stat().st_size, 0)], tmp_path / "parts" / f"{name}.parquet")
        if not v.ok:
            assert part.invalid and not part.trials, name
        if part.trials:
            assert v.ok, name


def test_the_catalog_status_is_the_verdict(bases, tmp_path):
    path, _b, _w = bases[0]
    root = tmp_path / "root"
    ep = read_episode(path)
    honest = root / ep.info.study / "episodes" / ep.info.arm / "trial-000000.mcap"
    forge(path, honest)
    forged = root / ep.info.study / "episodes" / ep.info.arm / "trial-000001.mcap"
    forge(path, forged, summary=lambda s: replace(s, U_total=99763.0), **_relabelled(1))
    duplicate = root / "zz-copy" / "episodes" / ep.info.arm / "trial-000000.mcap"  # after the original
    forge(path, duplicate)
    _columns, rows = ls(root, columns=("path", "status", "reason"))
    status = {r[0]: (r[1], r[2]) for r in rows}
    assert status[str(honest.relative_to(root))][0] == "ok"
    assert status[str(forged.relative_to(root))][0] == "invalid"
    assert "U_total" in status[str(forged.relative_to(root))][1]
    dup = status[str(duplicate.relative_to(root))]
    assert dup[0] == "invalid" and "duplicate episode id" in dup[1]
    with pytest.raises(EpisodeError, match="U_total"):
        check_episode(forged)


def test_a_consistently_relabelled_trial_validates_but_does_not_verify(bases, tmp_path):
    """Nothing in an episode's content implies which trial's draws made it: a copy that claims to be
    trial 7 everywhere (id, trial, spawn key, file name) is well formed and self-consistent, so
    validation passes it; re-simulating it from its claimed seed and spawn key does not."""
    from replay.verify import verify_episode

    path, _b, _w = bases[2]  # the single robot
    forged = _place(tmp_path, path, _relabelled(7))
    assert verdict(forged).ok
    result = verify_episode(forged)
    assert not result.ok and result.difference
