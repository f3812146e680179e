"""Evaluation plots: estimated against true effects, ACE by effect quantile, forecasts on scenes."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..constants import DIRECT_CAUSAL, FRAME_DT, INDIRECT_CAUSAL, NON_CAUSAL, PRED_FRAMES
from ..files import atomic_path


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, format="png")
    return path


def effect_scatter(pairs: dict, path: Path, title: str = "") -> Path:
    """Estimated against true effect for direct and indirect causal agents, with regression slopes."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(8, 4), sharex=True, sharey=True)
    true, est, cat = pairs["true"], pairs["estimated"], pairs["category"]
    top = float(np.percentile(np.concatenate([true, est]), 99.5)) if len(true) else 1.0
    for ax, code, name in ((axes[0], DIRECT_CAUSAL, "direct causal"), (axes[1], INDIRECT_CAUSAL, "indirect causal")):
        m = cat == code
        ax.scatter(true[m], est[m], s=3, alpha=0.3)
        ax.plot([0, top], [0, top], "k--", lw=1, label="estimated = true")
        if m.sum() > 2:
            slope, icpt = np.polyfit(true[m], est[m], 1)
            xs = np.array([0, top])
            ax.plot(xs, slope * xs + icpt, "r-", lw=1.5, label=f"fit: slope {slope:.2f}")
        ax.set_title(f"{name} ({int(m.sum())} agents)", fontsize=9)
        ax.set_xlabel("true effect (m)")
        ax.set_xlim(0, top)
        ax.set_ylim(0, top)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("estimated effect (m)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def ace_by_quantile(results: dict, path: Path, title: str = "") -> Path:
    """results: {method: [runs' ace_by_quantile lists]}, the first method the reference. Grouped bars
    per quantile of the true effect, each method's mean over its runs with the runs' spread (min to
    max): above the ACE itself, below each method's difference from the reference in millimetres, on
    a scale of its own, so that differences much smaller than the ACE still show, and read as small."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    vals = {m: np.array([[q["ace"] for q in run] for run in runs], dtype=float) for m, runs in results.items()}
    reference = next(iter(vals))
    ref_mean = vals[reference].mean(0)
    width = 0.8 / len(vals)
    for k, (method, v) in enumerate(vals.items()):
        x = np.arange(v.shape[1]) + (k - (len(vals) - 1) / 2) * width
        for ax, y in ((top, v), (bottom, (v - ref_mean) * 1000)):
            mean = y.mean(0)
            spread = np.stack([mean - y.min(0), y.max(0) - mean]) if len(y) > 1 else None
            ax.bar(x, mean, width * 0.9, yerr=spread, capsize=2, label=f"{method} ({len(y)})" if ax is top else None,
                   color=f"C{k}")
    edges = results[reference][0]
    bottom.set_xticks(range(len(edges)))
    bottom.set_xticklabels([f"{q['effect_from']:.2f}-{q['effect_to']:.2f}" for q in edges], fontsize=7)
    bottom.axhline(0, color="k", lw=0.8)
    bottom.set_xlabel("true effect quantile (m)")
    top.set_ylabel("ACE (m)")
    bottom.set_ylabel(f"ACE - {reference}'s (mm)", fontsize=8)
    top.set_title(title + "\n(bars: mean over runs; whiskers: min to max)", fontsize=9)
    top.legend(fontsize=7)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def forecast_scenes(past, future, forecasts, path: Path, title: str = "", columns: int = 3) -> Path:
    """Scenes with every agent's observed past, true future and forecast; the ego (slot 0) in black.

    past (S, N, 8, 2), future (S, N, 12, 2), forecasts (S, N, 12, 2).
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D
    S = len(past)
    rows = -(-S // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.6 * columns, 3.6 * rows + 0.5), squeeze=False)
    for ax in axes.flat[S:]:
        ax.axis("off")
    for s, ax in enumerate(axes.flat[:S]):
        for i in range(past.shape[1]):
            if not np.isfinite(past[s, i, -1]).all():
                continue
            ego = i == 0
            c, w = ("black", 2.0) if ego else ("#9e9e9e", 1.0)
            ax.plot(past[s, i, :, 0], past[s, i, :, 1], "-", color=c, lw=w)
            truth = np.vstack([past[s, i, -1:], future[s, i]])
            pred = np.vstack([past[s, i, -1:], forecasts[s, i]])
            ax.plot(truth[:, 0], truth[:, 1], "--", color=c, lw=w * 0.8)
            ax.plot(pred[:, 0], pred[:, 1], "-", color="#d1495b" if ego else "#e8a0a9", lw=w)
        ax.set_aspect("equal")
        ax.set_title(f"scene {s}", fontsize=8)
        ax.tick_params(labelsize=6)
    handles = [Line2D([], [], color="black", lw=2, label="ego: observed"),
               Line2D([], [], color="black", ls="--", label="true future"),
               Line2D([], [], color="#d1495b", lw=2, label="forecast"),
               Line2D([], [], color="#9e9e9e", label="others")]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    out = _save(fig, path)
    plt.close(fig)
    return out


def online_summary(summary: dict, scene, effect_pairs, latency_ms: dict, path: Path, title: str = "") -> Path:
    """The demo's picture: the newest forecasts on the crowd, estimated against true effects, and the
    latency of each output (``latency_ms``: output name -> ms from tracks to that output)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4))
    ax = axes[0]
    if scene is not None:
        ids, pos, forecasts = scene
        ax.scatter(pos[:, 0], pos[:, 1], s=25, c="tab:blue", label="tracks")
        for f in forecasts.values():
            ax.plot(f[:, 0], f[:, 1], "-", c="tab:green", lw=1)
        ax.plot([], [], "-", c="tab:green", label=f"forecasts ({PRED_FRAMES * FRAME_DT:.1f} s)")
        ax.set_aspect("equal")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title("last frame")
    ax = axes[1]
    if len(effect_pairs):
        est, true, cat = (np.array(v) for v in zip(*effect_pairs))
        for code, name, colour in ((NON_CAUSAL, "non-causal", "tab:gray"), (DIRECT_CAUSAL, "direct", "tab:red"),
                                   (INDIRECT_CAUSAL, "indirect", "tab:orange")):
            m = cat == code
            ax.scatter(true[m], est[m], s=3, alpha=0.3, c=colour, label=name)
        top = float(np.percentile(np.concatenate([true, est]), 99.5))
        ax.plot([0, top], [0, top], "k--", lw=1)
        ax.legend(fontsize=8)
    ax.set(xlabel="true effect (m)", ylabel="estimated effect (m)",
           title=f"online ACE {summary['ace']:.3f} m" if summary.get("ace") is not None else "online ACE")
    ax = axes[2]
    for (name, ms), colour in zip(latency_ms.items(), ("tab:purple", "tab:red")):
        if len(ms):
            ax.hist(ms, bins=40, color=colour, alpha=0.6,
                    label=f"{name}: p50 {np.percentile(ms, 50):.0f}, p95 {np.percentile(ms, 95):.0f} ms")
    ax.legend(fontsize=8)
    ade = summary.get("ade")
    cv = summary.get("cv_ade")
    ax.set(xlabel="tracks -> output (ms)", ylabel="frames",
           title="latency" + (f"; ADE {ade:.2f} m (CV {cv:.2f} m)" if ade is not None and cv is not None else ""))
    fig.suptitle(title)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out
