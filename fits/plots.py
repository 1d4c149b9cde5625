"""Figures of a fit (matplotlib, Agg backend): GRF model vs data, COP kinematics, errors."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_grf(result, path: str | Path | None = None):
    """Model (re-simulated) vs data GRF per leg on normalised stance time (body weights)."""
    legs = list(result.subject.legs)
    fig, axes = plt.subplots(2, len(legs), figsize=(5 * len(legs), 6), squeeze=False, sharex=True)
    data = result.subject.nondimensional_grf()
    for j, leg in enumerate(legs):
        g = result.gait.grf(leg)
        s = g["t"] / g["t"].iloc[-1]
        for i, f in enumerate(("fy", "fx")):
            ax = axes[i, j]
            ax.plot(s, g[f], label="model")
            if leg in data and data[leg].get(f) is not None:
                ax.plot(data[leg]["s"], data[leg][f], "--", label="data")
            ax.set_title(f"{leg}: {'vertical' if f == 'fy' else 'fore-aft'} GRF")
            ax.set_ylabel("body weights")
            ax.legend()
        axes[1, j].set_xlabel("normalised stance time")
    fig.tight_layout()
    return _save(fig, path)


def plot_cop(result, path: str | Path | None = None):
    """COP position, speed and acceleration over each leg's stance (thesis Fig. 3.8, 4.9)."""
    legs = list(result.subject.legs)
    sc = result.subject.scale
    fig, axes = plt.subplots(3, 1, figsize=(6, 8), sharex=True)
    for leg in legs:
        g = result.gait.grf(leg)
        s = (g["t"] / g["t"].iloc[-1]).to_numpy()
        t = g["t"].to_numpy()
        pos = g["cop"].to_numpy()
        sp = g["cop_speed"].to_numpy()
        acc = np.gradient(sp, t) if t.size > 2 else np.zeros_like(sp)
        axes[0].plot(s, pos * sc.factor("length"), label=leg)
        axes[1].plot(s, sp * sc.factor("speed"), label=leg)
        axes[2].plot(s, acc * sc.factor("speed") / sc.factor("time"), label=leg)
    for ax, lab in zip(axes, ("COP - COP(TD) [m]", "COP speed [m/s]", "COP acceleration [m/s^2]")):
        ax.set_ylabel(lab)
        ax.legend()
    axes[-1].set_xlabel("normalised stance time")
    fig.tight_layout()
    return _save(fig, path)


def plot_errors(result, path: str | Path | None = None):
    """|relative error| (%) per target and leg."""
    rows = [r for r in result.errors_table() if r["error_pct"] is not None]
    fig, ax = plt.subplots(figsize=(max(5, 0.6 * len(rows) + 2), 4))
    labels = [f"{r['output']}.{r['leg']}" if r["leg"] else r["output"] for r in rows]
    ax.bar(range(len(rows)), [abs(r["error_pct"]) for r in rows])
    ax.axhline(10, color="k", lw=0.8, ls=":")
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels(labels, rotation=60, ha="right")
    ax.set_ylabel("|error| [%]")
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path):
    if path is not None:
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return Path(path)
    return fig
