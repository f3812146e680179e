"""Pictures of labelled scenes (``causal-predict sim show``), in the style of the paper's appendix:
the ego in black, each neighbour coloured by its causal category for the ego, past solid, future dashed."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..constants import (
    AMBIGUOUS,
    CAUSAL_MIN,
    DIRECT_CAUSAL,
    FRAME_DT,
    INDIRECT_CAUSAL,
    NON_CAUSAL,
    OBS_FRAMES,
    PRED_FRAMES,
)

CATEGORY_STYLE = {
    NON_CAUSAL: ("non-causal", "#9e9e9e"),
    AMBIGUOUS: ("ambiguous", "#f2c14e"),
    DIRECT_CAUSAL: ("direct causal", "#d1495b"),
    INDIRECT_CAUSAL: ("indirect causal", "#2e86ab"),
}


def draw_scene(ax, traj, present, category, effects, ego: int = 0, title: str = "") -> None:
    """One scene on a matplotlib Axes. traj (N, F, 2); category and effects (N,) for the ego."""
    for i in np.flatnonzero(present):
        if i == ego:
            color, width, z = "black", 2.4, 3
        else:
            color, width, z = CATEGORY_STYLE.get(int(category[i]), ("", "#cccccc"))[1], 1.4, 2
        past, future = traj[i, :OBS_FRAMES], traj[i, OBS_FRAMES - 1:]
        ax.plot(past[:, 0], past[:, 1], "-", color=color, lw=width, zorder=z)
        ax.plot(future[:, 0], future[:, 1], "--", color=color, lw=width * 0.8, zorder=z)
        ax.plot(*past[0], "o", color=color, ms=3, zorder=z)
        ax.annotate("", xy=future[-1], xytext=future[-2],
                    arrowprops=dict(arrowstyle="->", color=color, lw=width * 0.8), zorder=z)
        if i != ego and np.isfinite(effects[i]) and effects[i] >= CAUSAL_MIN:
            ax.text(*past[-1], f"{effects[i]:.2f}", fontsize=6, color=color, zorder=4)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)


def render(data: dict, scenes, out: Path, columns: int = 3, ego: int = 0, title: str = "") -> Path:
    """A grid of scenes from a loaded dataset (see dataset.load) written as PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    scenes = list(scenes)
    rows = max(1, -(-len(scenes) // columns))
    cols = min(columns, len(scenes))
    # Panel height follows the scenes' shape, so a narrow street does not float in white space.
    pts = data["trajectories"][scenes].reshape(-1, 2)
    span = np.nanmax(pts, axis=0) - np.nanmin(pts, axis=0)
    aspect = float(np.clip(span[1] / max(span[0], 1e-6), 0.3, 1.2))
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.6 * aspect * rows + 0.9), squeeze=False)
    for ax in axes.flat[len(scenes):]:
        ax.axis("off")
    for ax, s in zip(axes.flat, scenes):
        draw_scene(ax, data["trajectories"][s], data["present"][s], data["category"][s, ego],
                   data["effects"][s, ego], ego, f"scene {s}: {int(data['present'][s].sum())} agents")
    handles = [Line2D([], [], color="black", lw=2.4, label="ego")]
    handles += [Line2D([], [], color=c, lw=1.4, label=name) for name, c in CATEGORY_STYLE.values()]
    handles += [Line2D([], [], color="gray", ls="-", label=f"observed ({OBS_FRAMES * FRAME_DT:.1f} s)"),
                Line2D([], [], color="gray", ls="--", label=f"future ({PRED_FRAMES * FRAME_DT:.1f} s)")]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=7, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 0.97 if title else 1))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from ..files import atomic_path
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=130, format="png")
    plt.close(fig)
    return out
