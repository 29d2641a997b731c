"""Draw an episode as the dissertation draws its worlds (docs/cli.md, “replay render”).

One cell per square, y upwards; what is drawn in a cell, by priority: a robot, an obstacle, food,
home. In the dissertation's palette (the default) real robots are red (heading E or unset), blue
(N) or purple (W), dark grey when their battery is empty; replayed (virtual) robots use the light
version of the same colour (light grey when dead); other headings, which the original never draws,
are orange. Food is green, brighter for heading E, darker for N, W and S; home and obstacles are
black. The ``accessible`` palette (:mod:`.palette`) draws the same things in colour-blind-safe
colours, home and obstacles apart.

Everything is rebuilt from the episode file: robots from ``/step`` (the state at the start of each
step), food from ``map.txt`` and the grab and push events of ``/events``.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from record.episode import read_episode

from .errors import ReplayError
from .palette import PALETTES, Palette
from .world_view import episode_map, world_states

__all__ = ["episode_frames", "frame_colors", "render_episode"]


def frame_colors(
    width: int, height: int, home, obstacles, food: dict, agents, palette: Palette = PALETTES["dissertation"]
) -> np.ndarray:
    """An RGB image (rows top to bottom = y from height−1 to 0) of one state."""
    img = np.ones((height, width, 3))
    for x, y in home:
        img[height - 1 - y, x] = palette.home
    for (x, y), h in food.items():
        img[height - 1 - y, x] = palette.food(h)
    for x, y in obstacles:
        img[height - 1 - y, x] = palette.obstacle
    for a in agents:
        img[height - 1 - a.y, a.x] = palette.robot(a.heading, a.battery, a.virtual)
    return img


@dataclass(frozen=True)
class _Marks:
    """What a cell colour alone cannot show: home cells under a robot, robots carrying food."""

    home_under: tuple[tuple[int, int], ...]
    carrying: tuple[tuple[int, int], ...]


def _marks(home, agents) -> _Marks:
    homes = {tuple(h) for h in home}
    return _Marks(
        tuple(sorted({(a.x, a.y) for a in agents if (a.x, a.y) in homes})),
        tuple(sorted({(a.x, a.y) for a in agents if a.has_food})),
    )


def _episode(path: Path, palette: Palette) -> tuple[str, list[np.ndarray], list[_Marks], list[int], bool]:
    ep = read_episode(path)
    grid = episode_map(ep)
    frames, marks, steps, virtual = [], [], [], False
    for step, food in world_states(ep, grid):
        frames.append(frame_colors(grid.width, grid.height, grid.home, grid.obstacles, food, step.agents, palette))
        marks.append(_marks(grid.home, step.agents))
        steps.append(step.step)
        virtual = virtual or any(a.virtual for a in step.agents)
    return ep.info.episode_id, frames, marks, steps, virtual


def episode_frames(path: Path, palette: str = "dissertation") -> tuple[str, list[np.ndarray]]:
    """The episode id and one RGB image per step (cell colours only; :func:`render_episode` adds the
    marks, legend and step counter)."""
    episode_id, frames, *_ = _episode(path, _palette(palette))
    return episode_id, frames


def _palette(name: str) -> Palette:
    try:
        return PALETTES[name]
    except KeyError:
        raise ReplayError(f"no palette {name!r}; palettes: {', '.join(PALETTES)}") from None


#: The legend: (label, colour) — what the colours mean.
def _legend(virtual: bool, palette: Palette) -> list[tuple[str, tuple[float, float, float]]]:
    robot, food = palette.robot, palette.food
    items = [
        ("robot heading E", robot(1, 1, False)),
        ("robot heading N", robot(3, 1, False)),
        ("robot heading W", robot(5, 1, False)),
        ("robot, battery empty", robot(1, 0, False)),
    ]
    if virtual:
        items += [("replayed robot (E)", robot(1, 1, True)), ("replayed robot (N)", robot(3, 1, True))]
    items += [("food heading E", food(1)), ("food heading N", food(3)), ("food heading W", food(5))]
    if palette.home == palette.obstacle:
        items.append(("home, obstacle", palette.home))
    else:
        items += [("home", palette.home), ("obstacle", palette.obstacle)]
    return items


def render_episode(
    path: Path,
    out: Path,
    *,
    step: int | None = None,
    scale: int = 16,
    fps: float = 8.0,
    every: int = 1,
    palette: str = "dissertation",
    progress: bool = False,
) -> Path:
    """Write a picture (``.png``: one step, default the last) or an animation (``.gif``, ``.mp4``).

    Every picture carries a legend; a robot carrying food has a dot in the colour of food heading E,
    a home cell under a robot a black frame; animations show the step number. ``palette``:
    ``dissertation`` or ``accessible`` (:mod:`replay.palette`); ``progress``: a bar on stderr (on a
    terminal) over an animation's frames.

    Raises:
        ReplayError: unknown output type or palette, a step out of range, or ``.mp4`` without ffmpeg.
    """
    chosen_palette = _palette(palette)
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ReplayError(f"{out}: the output must end in .png, .gif or .mp4")
    episode_id, frames, marks, steps, virtual = _episode(path, chosen_palette)
    if not frames:
        raise ReplayError(f"{path}: the episode has no steps to draw")
    out.parent.mkdir(parents=True, exist_ok=True)
    legend = _legend(virtual, chosen_palette)
    dot = chosen_palette.food(1)
    if suffix == ".png":
        index = len(frames) - 1 if step is None else step
        if not 0 <= index < len(frames):
            raise ReplayError(f"{path}: step {index} is outside 0..{len(frames) - 1}")
        _png(frames[index], marks[index], legend, out, title=f"{episode_id} — step {steps[index]}", dot=dot)
        return out
    chosen = list(range(0, len(frames), every))
    if suffix == ".gif":
        from tqdm import tqdm

        images = [
            _gif_frame(frames[k], marks[k], legend, scale, f"{episode_id} | step {steps[k]}", dot)
            for k in tqdm(chosen, desc=f"render {out.name}", unit="frame", disable=None if progress else True)
        ]
        images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return out
    if shutil.which("ffmpeg") is None:
        raise ReplayError("writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.animation as animation
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    im = ax.imshow(np.asarray(_gif_frame(frames[0], marks[0], legend, 8, "", dot)), interpolation="nearest")
    ax.set_axis_off()

    def update(k: int):
        i = chosen[k]
        im.set_data(np.asarray(_gif_frame(frames[i], marks[i], legend, 8, f"{episode_id} | step {steps[i]}", dot)))
        return (im,)

    anim = animation.FuncAnimation(fig, update, frames=len(chosen), blit=True)
    anim.save(out, writer=animation.FFMpegWriter(fps=fps))  # type: ignore[arg-type]  # ffmpeg takes fractional rates
    plt.close(fig)
    return out


def _rgb(color: tuple[float, float, float]) -> tuple[int, int, int]:
    r, g, b = (round(c * 255) for c in color)
    return r, g, b


def _gif_frame(frame: np.ndarray, marks: _Marks, legend, scale: int, caption: str, dot):  # -> PIL.Image.Image
    """One animation frame: the cells at ``scale`` px, the marks, a caption above and the legend beside."""
    from PIL import Image, ImageDraw, ImageFont

    h = frame.shape[0]
    cells = Image.fromarray((np.repeat(np.repeat(frame, scale, axis=0), scale, axis=1) * 255).astype(np.uint8))
    draw = ImageDraw.Draw(cells)
    for x, y in marks.home_under:
        top, left = (h - 1 - y) * scale, x * scale
        draw.rectangle((left, top, left + scale - 1, top + scale - 1), outline=(0, 0, 0), width=max(1, scale // 8))
    for x, y in marks.carrying:
        cx, cy, r = x * scale + scale / 2, (h - 1 - y) * scale + scale / 2, max(1.0, scale / 5)
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=_rgb(dot), outline=(0, 0, 0))
    font = ImageFont.load_default()
    line = 14
    key = max(8, line - 4)
    panel_w = 170
    height = max(cells.height, line * (len(legend) + 2)) + line + 6
    canvas = Image.new("RGB", (cells.width + panel_w + 8, height), (255, 255, 255))
    canvas.paste(cells, (0, line + 6))
    draw = ImageDraw.Draw(canvas)
    draw.text((2, 2), caption, fill=(0, 0, 0), font=font)
    x0, y0 = cells.width + 8, line + 6
    items = [*legend, ("carrying food", None)]
    for i, (label, color) in enumerate(items):
        y = y0 + i * line
        if color is None:
            draw.rectangle((x0, y, x0 + key, y + key), fill=_rgb(legend[0][1]), outline=(0, 0, 0))
            draw.ellipse((x0 + key / 4, y + key / 4, x0 + 3 * key / 4, y + 3 * key / 4), fill=_rgb(dot))
        else:
            draw.rectangle((x0, y, x0 + key, y + key), fill=_rgb(color), outline=(128, 128, 128))
        draw.text((x0 + key + 5, y - 1), label, fill=(0, 0, 0), font=font)
    return canvas


def _png(frame: np.ndarray, marks: _Marks, legend, out: Path, *, title: str, dot) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    h, w, _ = frame.shape
    fig, ax = plt.subplots(figsize=(max(4.0, w / 4) + 2.5, max(4.0, h / 4)))
    ax.imshow(frame, interpolation="nearest", extent=(-0.5, w - 0.5, -0.5, h - 0.5))
    for x, y in marks.home_under:
        ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, edgecolor="black", linewidth=1.5))
    if marks.carrying:
        xs, ys = zip(*marks.carrying, strict=True)
        ax.scatter(xs, ys, s=12, c=[dot], edgecolors="black", linewidths=0.5, zorder=3)
    ax.set_xticks(range(0, w, max(1, w // 10)))
    ax.set_yticks(range(0, h, max(1, h // 10)))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(title, fontsize=10)
    handles: list[Artist] = [Patch(facecolor=c, edgecolor="grey", label=label) for label, c in legend]
    handles += [
        Line2D(
            [],
            [],
            marker="o",
            linestyle="",
            markerfacecolor=dot,
            markeredgecolor="black",
            markersize=5,
            label="carrying food",
        ),
        Patch(facecolor="white", edgecolor="black", label="home under a robot"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    fig.savefig(out, bbox_inches="tight", dpi=150, metadata={"Software": "groundhog"})
    plt.close(fig)
