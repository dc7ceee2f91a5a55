"""The figures of ``lookout report``, drawn with matplotlib (Agg) and imageio.

Each function takes plain numbers and writes one file; none reads run folders or eval files,
so the figures depend only on what :mod:`lookout.commands.report.command` aggregates. The thesis figures they
reproduce: 5.1 and 5.2 (:func:`class_bar_chart`), 5.4 (:func:`episode_strip`,
:func:`episode_gif`) and 5.5 (:func:`coverage_heatmaps`); plus :func:`learning_curves`.
Colours follow the thesis: the first metric of a bar group orange, the second blue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lookout.commands.extras import optional_import

#: The colour of each metric of a bar group, in order.
BAR_COLOURS = ("tab:orange", "tab:blue", "tab:green", "tab:red")
DPI = 120


@dataclass
class Bars:
    """The means of one bar group, one per metric, with their error bars."""

    label: str
    means: list[float]
    stds: list[float]


@dataclass
class Curve:
    """One configuration's learning curve: mean over seeds and the min-max band."""

    label: str
    timesteps: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    seeds: int


@dataclass
class CoveragePanel:
    """Steps each field cell was in view; ``counts[row][col]``, row = y, col = x."""

    label: str
    counts: np.ndarray
    cells_per_m: float


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    matplotlib = optional_import("matplotlib", "lookout report")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    pyplot().close(fig)
    return path


def class_bar_chart(groups: list[Bars], labels: list[str], path: Path, title: str, error_bars: str) -> Path:
    """One bar per metric (``labels``, coloured by :data:`BAR_COLOURS`) per group with black
    error bars (figures 5.1, 5.2)."""
    plt = pyplot()
    x = np.arange(len(groups))
    width_bars = 0.76 / max(1, len(labels))
    fig, ax = plt.subplots(figsize=(max(4.5, 1.4 * len(groups) + 1.5), 4.0))
    error_style = {"capsize": 4, "ecolor": "black"}
    for k, (label, colour) in enumerate(zip(labels, BAR_COLOURS, strict=False)):
        offset = (k - (len(labels) - 1) / 2) * width_bars
        ax.bar(x + offset, [g.means[k] for g in groups], width_bars, yerr=[g.stds[k] for g in groups], color=colour, label=label, **error_style)
    ax.set_xticks(x, [g.label for g in groups], rotation=20 if len(groups) > 3 else 0, ha="right" if len(groups) > 3 else "center")
    tops = [mean + std for g in groups for mean, std in zip(g.means, g.stds, strict=True)]
    ax.set_ylim(0.0, max(1.0, *tops) * 1.02)
    ax.set_ylabel("mean over the episode")
    ax.set_title(f"{title}\n(error bars: {error_bars})", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.grid(axis="y", alpha=0.3)
    return save(fig, path)


def learning_curves(curves: list[Curve], path: Path) -> Path:
    """``rollout/ep_rew_mean`` over timesteps: mean over seeds, min-max band shaded."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for curve in curves:
        (line,) = ax.plot(curve.timesteps, curve.mean, label=f"{curve.label} ({curve.seeds} seed{'s' if curve.seeds != 1 else ''})")
        ax.fill_between(curve.timesteps, curve.low, curve.high, color=line.get_color(), alpha=0.25, linewidth=0)
    ax.set_xlabel("timesteps")
    ax.set_ylabel("rollout/ep_rew_mean (episode return)")
    ax.set_title("Learning curves (mean over seeds, band: min-max)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)


def coverage_heatmaps(panels: list[CoveragePanel], path: Path) -> Path:
    """One heatmap per panel, the grid's own shape (x right, y up, origin at a corner)."""
    plt = pyplot()
    columns = min(3, len(panels))
    rows = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.8 * columns, 3.4 * rows), squeeze=False)
    for ax, panel in zip(axes.flat, panels):
        length_m = panel.counts.shape[1] / panel.cells_per_m
        width_m = panel.counts.shape[0] / panel.cells_per_m
        image = ax.imshow(panel.counts, origin="lower", extent=(0.0, length_m, 0.0, width_m), cmap="inferno", vmin=0.0, interpolation="nearest", aspect="equal")
        ax.set_title(panel.label, fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        fig.colorbar(image, ax=ax, label="steps observed", shrink=0.85)
    for ax in axes.flat[len(panels):]:
        ax.axis("off")
    fig.tight_layout()
    return save(fig, path)


def episode_strip(frames: list[np.ndarray], times_s: list[float], path: Path, title: str) -> Path:
    """Frames side by side, each titled with its game time (figure 5.4)."""
    plt = pyplot()
    height_px, width_px = frames[0].shape[:2]
    panel_width_in = 2.8
    fig, axes = plt.subplots(1, len(frames), figsize=(panel_width_in * len(frames), panel_width_in * height_px / width_px + 0.7), squeeze=False)
    for ax, frame, time_s in zip(axes.flat, frames, times_s):
        ax.imshow(frame)
        ax.set_title(f"t = {time_s:.1f} s", fontsize=9)
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path)


def episode_gif(frames: list[np.ndarray], frame_interval_s: float, path: Path) -> Path:
    """An animated GIF that plays the frames in game time, looping."""
    iio = optional_import("imageio.v3", "lookout report")
    iio.imwrite(path, np.stack(frames), extension=".gif", duration=frame_interval_s * 1000.0, loop=0)
    return path
