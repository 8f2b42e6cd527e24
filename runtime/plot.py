"""Pictures of a run like the paper's Figures 4 and 7: the agents where they started, and
where they ended with the paths they took, coloured by group, headings as arrows."""

from __future__ import annotations

from typing import Any

import numpy as np

from hitabc.core.fileio import write_with

GROUP_COLOURS = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]


#: A world's obstacles as (discs (x, y, r) per row, boxes (x0, y0, x1, y1) per row), or None.
Obstacles = tuple[np.ndarray, np.ndarray] | None
_NONE3, _NONE4 = np.zeros((0, 3)), np.zeros((0, 4))
#: The fill of obstacles: a warm grey that nothing else in a picture uses.
OBSTACLE_FILL = "#a89f91"


def _colour(group: int) -> str:
    return "#555555" if group < 0 else GROUP_COLOURS[group % len(GROUP_COLOURS)]


def _agents(
    ax: Any,
    pos: np.ndarray,
    heading: np.ndarray,
    groups: np.ndarray,
    names: dict[int, str],
    arrow: float,
) -> None:
    for g in sorted(set(groups.tolist())):
        m = groups == g
        ax.scatter(
            pos[m, 0],
            pos[m, 1],
            s=28,
            c=_colour(g),
            label=names.get(g, f"group {g}"),
            zorder=3,
            edgecolors="black",
            linewidths=0.4,
        )
        ax.quiver(
            pos[m, 0],
            pos[m, 1],
            np.cos(heading[m]) * arrow,
            np.sin(heading[m]) * arrow,
            color=_colour(g),
            angles="xy",
            scale_units="xy",
            scale=1,
            width=0.004,
            zorder=4,
        )


def _frame(
    ax: Any,
    markers: dict[str, tuple[float, float]],
    lo: np.ndarray,
    hi: np.ndarray,
    title: str,
    obstacles: Obstacles = None,
) -> None:
    """The still parts of a panel: obstacles (grey discs and boxes), markers, axes."""
    from matplotlib.patches import Circle, Rectangle

    circles, boxes = obstacles or (_NONE3, _NONE4)
    for x, y, r in np.asarray(circles, dtype=np.float64).reshape(-1, 3):
        ax.add_patch(Circle((x, y), r, fc=OBSTACLE_FILL, ec="0.35", lw=0.8, zorder=1))
    for x0, y0, x1, y1 in np.asarray(boxes, dtype=np.float64).reshape(-1, 4):
        ax.add_patch(
            Rectangle((x0, y0), x1 - x0, y1 - y0, fc=OBSTACLE_FILL, ec="0.35", lw=0.8, zorder=1)
        )
    for name, (x, y) in markers.items():
        ax.scatter([x], [y], marker="*", s=220, c="gold", edgecolors="black", zorder=5)
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25)


def _obstacle_corners(obstacles: Obstacles) -> np.ndarray:
    """Corners of the boxes around every obstacle, so that the bounds show them whole."""
    if obstacles is None:
        return np.zeros((0, 2))
    c = np.asarray(obstacles[0], dtype=np.float64).reshape(-1, 3)
    b = np.asarray(obstacles[1], dtype=np.float64).reshape(-1, 4)
    return np.concatenate([c[:, :2] - c[:, 2:], c[:, :2] + c[:, 2:], b[:, :2], b[:, 2:]]).reshape(
        -1, 2
    )


def _padded_bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box around the points, with 8% of its larger side (at least 4 units) added."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.08 * max(float(np.max(hi - lo)), 4.0)
    return lo - pad, hi + pad


def plot_run(
    path: str,
    start_pos: np.ndarray,
    start_heading: np.ndarray,
    end_pos: np.ndarray,
    end_heading: np.ndarray,
    groups: np.ndarray,
    group_names: dict[int, str],
    markers: dict[str, tuple[float, float]],
    trajectory: np.ndarray | None = None,
    title: str = "",
    subtitle: str = "",
    obstacles: Obstacles = None,
) -> None:
    """Two panels, start and end, written atomically as PNG (or any matplotlib format);
    `obstacles` is (the world's discs (x, y, r), its boxes (x0, y0, x1, y1))."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = _padded_bounds(
        np.concatenate(
            [
                start_pos,
                end_pos,
                np.array(list(markers.values()) or [(0.0, 0.0)]),
                _obstacle_corners(obstacles),
            ]
        )
    )
    arrow = 0.04 * float(np.max(hi - lo))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.4))
    _frame(axes[0], markers, lo, hi, "start", obstacles)
    _agents(axes[0], start_pos, start_heading, groups, group_names, arrow)
    _frame(axes[1], markers, lo, hi, subtitle or "end", obstacles)
    if trajectory is not None and len(trajectory) > 1:
        for i in range(trajectory.shape[1]):
            axes[1].plot(
                trajectory[:, i, 0],
                trajectory[:, i, 1],
                lw=0.6,
                alpha=0.45,
                c=_colour(int(groups[i])),
                zorder=2,
            )
    _agents(axes[1], end_pos, end_heading, groups, group_names, arrow)
    handles, labels = axes[1].get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=False))
    fig.legend(uniq.values(), uniq.keys(), loc="lower center", ncol=len(uniq), fontsize=9)
    if title:
        fig.suptitle(title, fontsize=12)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    write_with(
        path,
        lambda tmp: fig.savefig(
            tmp, dpi=110, format=path.rsplit(".", 1)[-1] if "." in path else "png"
        ),
    )
    plt.close(fig)


def animate_run(
    path: str,
    trajectory: np.ndarray,
    groups: np.ndarray,
    group_names: dict[int, str],
    markers: dict[str, tuple[float, float]],
    title: str = "",
    frames: int = 120,
    fps: int = 15,
    obstacles: Obstacles = None,
) -> None:
    """An animated GIF of the recorded positions (at most `frames` of them, evenly spaced,
    the last always included), written atomically. Matplotlib draws the still parts once
    (axes, markers, legend); every frame is that picture with the agents drawn on it as
    dots by Pillow, in a palette fixed up front, so a frame costs a copy and a few hundred
    ellipses instead of a figure render and a quantisation."""
    from PIL import ImageDraw

    picks = np.unique(
        np.linspace(0, len(trajectory) - 1, min(frames, len(trajectory))).round().astype(int)
    )
    shown = trajectory[picks]
    present = sorted(set(groups.tolist()))
    base, ink, pixels, radius = _still_picture(
        shown, present, group_names, markers, title, obstacles
    )
    colour_of = {g: ink[k] for k, g in enumerate(present)}
    order = [(colour_of[int(g)], i) for i, g in enumerate(groups.tolist())]
    images = []
    for k in range(len(shown)):
        img = base.copy()
        draw = ImageDraw.Draw(img)
        for colour, i in order:
            x, y = pixels[k, i]
            box = (x - radius, y - radius, x + radius, y + radius)
            draw.ellipse(box, fill=colour, outline=ink[-1])
        images.append(img)
    duration = int(round(1000 / fps))

    def save(tmp: str) -> None:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0
        )

    write_with(path, save)


def _still_picture(
    shown: np.ndarray,
    present: list[int],
    group_names: dict[int, str],
    markers: dict[str, tuple[float, float]],
    title: str,
    obstacles: Obstacles = None,
) -> tuple[Any, list[int], np.ndarray, float]:
    """(the still parts of every frame as a palette image, the palette indices of the
    groups' colours and of black, the agents' pixel positions per frame, a dot's radius)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    lo, hi = _padded_bounds(
        np.concatenate(
            [
                shown.reshape(-1, 2),
                np.array(list(markers.values()) or [(0.0, 0.0)]),
                _obstacle_corners(obstacles),
            ]
        )
    )
    fig, ax = plt.subplots(figsize=(6, 6), dpi=100)
    _frame(ax, markers, lo, hi, title, obstacles)
    for g in present:
        label = group_names.get(g, f"group {g}")
        ax.scatter([], [], s=22, c=_colour(g), label=label, edgecolors="black", linewidths=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
    still = Image.fromarray(rgba[:, :, :3].copy())
    pixels = ax.transData.transform(shown.reshape(-1, 2)).reshape(shown.shape)
    radius = max(2.0, float(np.sqrt(22.0) / 2.0 * fig.dpi / 72.0))
    plt.close(fig)
    base, ink = _palette_image(still, [_colour(g) for g in present])
    pixels[..., 1] = base.height - pixels[..., 1]
    return base, ink, pixels, radius


def _palette_image(still: Any, colours: list[str]) -> tuple[Any, list[int]]:
    """The still picture in a palette of its own colours plus the groups' and black, and
    the palette indices of the groups' colours (then black's, last)."""
    from PIL import Image, ImageColor

    wanted = [ImageColor.getrgb(c)[:3] for c in colours] + [(0, 0, 0)]
    # A strip of the wanted colours, so the adaptive palette keeps each of them exactly.
    strip = Image.new("RGB", (still.width, 8 * len(wanted)))
    for k, rgb in enumerate(wanted):
        strip.paste(rgb, (0, 8 * k, still.width, 8 * k + 8))
    both = Image.new("RGB", (still.width, still.height + strip.height))
    both.paste(still, (0, 0))
    both.paste(strip, (0, still.height))
    pal = both.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    ink: list[int] = []
    for k in range(len(wanted)):
        value = pal.getpixel((0, still.height + 8 * k + 4))
        ink.append(int(value) if isinstance(value, int | float) else 0)
    return pal.crop((0, 0, still.width, still.height)), ink
