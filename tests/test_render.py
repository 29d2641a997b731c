"""``groundhog replay render`` draws episodes in the dissertation's colours, or colour-blind-safe ones."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from groundhog.cli import main
from record.config import load_study
from record.run import RunOptions, record_study
from replay.errors import ReplayError
from replay.render import episode_frames, render_episode
from tests.conftest import STUDIES


@pytest.fixture(scope="module")
def swarm_episode(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    study = load_study(STUDIES / "diverse-swarm-map-d.toml")
    record_study(study, out=out, trials=1, arms=["ate-d"], run=RunOptions(workers=1, progress=False))
    return out / "diverse-swarm-map-d" / "episodes" / "ate-d" / "trial-000000.mcap"


def test_frames_show_robots_food_and_home(swarm_episode):
    episode_id, frames = episode_frames(swarm_episode)
    assert episode_id.endswith("ate-d/000000") and len(frames) == 300
    first = frames[0]
    assert first.shape == (25, 25, 3)
    # robot 0 (personality 16, heading E) starts at (13, 14): red; robot 6 (heading N) at (13, 10): blue
    assert tuple(first[24 - 14, 13]) == (1.0, 0.0, 0.0)
    assert tuple(first[24 - 10, 13]) == (0.0, 0.0, 1.0)
    assert tuple(first[24 - 12, 12]) == (0.0, 0.0, 0.0)  # home
    assert tuple(first[24 - 20, 4]) == (0.0, 1.0, 0.0)  # NW food, heading E: bright green
    assert tuple(first[24 - 4, 20]) == (0.0, 0.4, 0.0)  # SE food, heading S: dark green
    greens = [np.sum((f[:, :, 1] > 0) & (f[:, :, 0] == 0) & (f[:, :, 2] == 0)) for f in frames]
    assert greens[-1] < greens[0]  # food gets collected


def test_png_and_gif(tmp_path, swarm_episode, capsys):
    assert main(["replay", "render", str(swarm_episode), "--out", str(tmp_path / "s.png"), "--step", "10"]) == 0
    assert Image.open(tmp_path / "s.png").size[0] > 300
    render_episode(swarm_episode, tmp_path / "a.gif", every=50, scale=4)
    gif = Image.open(tmp_path / "a.gif")
    assert gif.n_frames == 6 and gif.size[0] > 100 + 150  # the 25x25 cells at 4 px and the legend beside them
    assert gif.size[1] >= 100 + 14  # and the step counter above


def test_animations_mark_carried_food_and_home_under_a_robot_and_count_the_steps(swarm_episode):
    from record.episode import read_episode
    from replay.palette import PALETTES
    from replay.render import _gif_frame, _legend, _marks
    from replay.world_view import episode_map

    ep = read_episode(swarm_episode)
    _id, frames = episode_frames(swarm_episode)
    grid_home = {tuple(h) for h in episode_map(ep).home}
    steps = ep.steps()
    k = next(i for i, s in enumerate(steps) if any(a.has_food for a in s.agents))
    carrier = next(a for a in steps[k].agents if a.has_food)
    scale = 10
    legend, dot = _legend(False, PALETTES["dissertation"]), (0.0, 1.0, 0.0)
    marks = _marks(grid_home, steps[k].agents)
    image = np.asarray(_gif_frame(frames[k], marks, legend, scale, f"step {k}", dot).convert("RGB"))
    top = 20  # the caption band
    cx, cy = carrier.x * scale + scale // 2, top + (24 - carrier.y) * scale + scale // 2
    assert tuple(image[cy, cx]) == (0, 255, 0)  # a green dot on the robot's cell
    assert tuple(image[cy - scale // 2 + 1, cx - scale // 2 + 1]) != (0, 255, 0)  # its corner keeps the robot's colour
    h = next(i for i, s in enumerate(steps) if any((a.x, a.y) in grid_home for a in s.agents))
    at_home = next(a for a in steps[h].agents if (a.x, a.y) in grid_home)
    framed = np.asarray(
        _gif_frame(
            frames[h],
            _marks(grid_home, steps[h].agents),
            legend,
            scale,
            "",
            dot,
        ).convert("RGB")
    )
    left, upper = at_home.x * scale, top + (24 - at_home.y) * scale
    assert tuple(framed[upper + scale // 2, left]) == (0, 0, 0)  # the cell's frame: home is under the robot
    a = np.asarray(_gif_frame(frames[0], marks, legend, scale, "step 0", dot).convert("RGB"))
    b = np.asarray(_gif_frame(frames[0], marks, legend, scale, "step 299", dot).convert("RGB"))
    assert (a[:top] != b[:top]).any() and (a[top:] == b[top:]).all()  # only the counter differs


def test_bad_requests_are_clear(tmp_path, swarm_episode):
    with pytest.raises(ReplayError, match=r"must end in \.png, \.gif or \.mp4"):
        render_episode(swarm_episode, tmp_path / "x.jpg")
    with pytest.raises(ReplayError, match=r"step 999 is outside 0\.\.299"):
        render_episode(swarm_episode, tmp_path / "x.png", step=999)


def test_the_accessible_palette_keeps_every_colour_apart_under_each_colour_vision_deficiency():
    from replay.palette import PALETTES, separation

    for vision, (distance, a, b) in separation(PALETTES["accessible"]).items():
        assert distance >= 15.0, f"{vision}: {a} and {b} are only {distance:.1f} ΔE apart"
    dissertation = separation(PALETTES["dissertation"])["normal"]
    assert dissertation[0] == 0.0 and {dissertation[1], dissertation[2]} == {"home", "obstacle"}  # why it exists


def test_render_draws_in_the_palette_asked_for(tmp_path, swarm_episode):
    from replay.palette import PALETTES

    _id, frames = episode_frames(swarm_episode, palette="accessible")
    first = frames[0]
    safe = PALETTES["accessible"]
    assert tuple(first[24 - 14, 13]) == pytest.approx(safe.robot(1, 1, False))  # robot heading E
    assert tuple(first[24 - 12, 12]) == pytest.approx(safe.home)  # home, no longer the obstacles' black
    assert safe.home != safe.obstacle
    out = tmp_path / "safe.png"
    assert main(["replay", "render", str(swarm_episode), "--out", str(out), "--palette", "accessible"]) == 0
    assert Image.open(out).size[0] > 300
    with pytest.raises(ReplayError, match="no palette 'neon'; palettes: dissertation, accessible"):
        render_episode(swarm_episode, tmp_path / "x.png", palette="neon")
