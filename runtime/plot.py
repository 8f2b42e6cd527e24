"""Pictures of a run like the paper's Figures 4 and 7: the agents where they started, and
where they ended with the paths they took, coloured by group, headings as arrows."""

from __future__ import annotations

from typing import Any

import numpy as np

from hitabc.core.fileio import write_with

GROUP_COLOURS = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]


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
    ax: Any, markers: dict[str, tuple[float, float]], lo: np.ndarray, hi: np.ndarray, title: str
) -> None:
    for name, (x, y) in markers.items():
        ax.scatter([x], [y], marker="*", s=220, c="gold", edgecolors="black", zorder=5)
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25)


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
) -> None:
    """Two panels, start and end, written atomically as PNG (or any matplotlib format)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = _padded_bounds(
        np.concatenate([start_pos, end_pos, np.array(list(markers.values()) or [(0.0, 0.0)])])
    )
    arrow = 0.04 * float(np.max(hi - lo))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.4))
    _frame(axes[0], markers, lo, hi, "start")
    _agents(axes[0], start_pos, start_heading, groups, group_names, arrow)
    _frame(axes[1], markers, lo, hi, subtitle or "end")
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
) -> None:
    """An animated GIF of the recorded positions (at most `frames` of them, evenly spaced,
    the last always included), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    picks = np.unique(
        np.linspace(0, len(trajectory) - 1, min(frames, len(trajectory))).round().astype(int)
    )
    shown = trajectory[picks]
    lo, hi = _padded_bounds(
        np.concatenate([shown.reshape(-1, 2), np.array(list(markers.values()) or [(0.0, 0.0)])])
    )
    fig, ax = plt.subplots(figsize=(6, 6))
    _frame(ax, markers, lo, hi, title)
    dots = {}
    for g in sorted(set(groups.tolist())):
        m = groups == g
        dots[g] = (
            m,
            ax.scatter(
                shown[0, m, 0],
                shown[0, m, 1],
                s=22,
                c=_colour(g),
                label=group_names.get(g, f"group {g}"),
                zorder=3,
                edgecolors="black",
                linewidths=0.3,
            ),
        )
    ax.legend(loc="upper right", fontsize=8)

    def draw(k: int) -> list[Any]:
        for m, artist in dots.values():
            artist.set_offsets(shown[k][m])
        return [artist for _, artist in dots.values()]

    anim = FuncAnimation(fig, draw, frames=len(shown), blit=True)
    write_with(path, lambda tmp: anim.save(tmp, writer=PillowWriter(fps=fps)))
    plt.close(fig)
