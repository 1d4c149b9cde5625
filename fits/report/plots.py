"""Figures of a fit (matplotlib, Agg backend): GRF model vs data, COP kinematics, errors.

From plain data (several models of one subject, a whole store; used by
:mod:`slipfit.fits.report.build`): :func:`plot_subject_grf`, :func:`plot_subject_cop`,
:func:`plot_subject_errors`, :func:`plot_error_heatmap`, and :func:`plot_solution_map` of a
:func:`slipfit.ocp.solution_map.solution_map` DataFrame (thesis Fig. 3.9).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from slipfit.models.outputs import OUTPUT_KINDS  # noqa: E402
from slipfit.ocp.solution_map import SKIPPED  # noqa: E402

from ..fitting.metrics import GOOD_ERROR_PCT  # noqa: E402
from .maps import ERROR_OUTPUT  # noqa: E402


#: GRF component -> panel title.
_GRF_NAMES = {"fy": "vertical GRF $F_y$", "fx": "fore-aft GRF $F_x$"}


def _r2_text(r2: Any) -> str:
    return f", $R^2$ = {r2:.3f}" if isinstance(r2, (int, float)) and math.isfinite(r2) else ""


def plot_subject_grf(curves: Mapping[str, Mapping[str, Any]], legs: Sequence[str],
                     data: Mapping[str, Mapping[str, Any]] | None = None,
                     r2: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
                     path: str | Path | None = None, title: str | None = None):
    """Model vs data GRF of one subject, per leg, on normalised stance time.

    Parameters
    ----------
    curves : {model: {leg: DataFrame}}
        Model stances with columns ``s`` (t / t_LO, 0 = touchdown, 1 = lift-off), ``fx``, ``fy``
        (body weights), e.g. from :func:`slipfit.fits.report.model_curves`.
    legs : two leg names (columns of the figure).
    data : {leg: {"s", "fx", "fy"}}, optional
        Measured curves on normalised stance time in body weights
        (:meth:`Subject.nondimensional_grf`); a missing component is skipped.
    r2 : {model: {leg: {"fy": R^2, "fx": R^2}}}, optional
        Adjusted R^2 of each model curve against the data, shown in the legend.
    path : str or Path, optional
        PNG to write (else the Figure is returned).
    title : str, optional
    """
    data = data or {}
    r2 = r2 or {}
    fig, axes = plt.subplots(2, len(legs), figsize=(5.2 * len(legs), 6.4), squeeze=False,
                             sharex=True)
    for j, leg in enumerate(legs):
        for i, f in enumerate(("fy", "fx")):
            ax = axes[i, j]
            d = data.get(leg) or {}
            if d.get(f) is not None:
                ax.plot(d["s"], d[f], color="k", ls="--", lw=1.6, label="data")
            for model, per_leg in curves.items():
                c = per_leg.get(leg)
                if c is None:
                    continue
                val = ((r2.get(model) or {}).get(leg) or {}).get(f) if d.get(f) is not None else None
                ax.plot(c["s"], c[f], lw=1.4, label=f"{model} model{_r2_text(val)}")
            ax.axhline(0, color="0.6", lw=0.6)
            what = "model vs data" if d.get(f) is not None else "model only (no measured curve)"
            ax.set_title(f"leg {leg}: {_GRF_NAMES[f]}, {what}", fontsize=10)
            ax.set_ylabel("GRF [body weights]")
            ax.legend(fontsize=8)
        axes[1, j].set_xlabel("normalised stance time t / t$_{LO}$ [-] (0 = touchdown)")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_subject_cop(curves: Mapping[str, Mapping[str, Any]], legs: Sequence[str],
                     scale: Any = None, path: str | Path | None = None, title: str | None = None):
    """COP position, speed and acceleration over each leg's stance (thesis Fig. 3.8, 4.9).

    Parameters
    ----------
    curves : {model: {leg: DataFrame}}
        Columns ``s`` (normalised stance time), ``cop`` (p - p(TD), l0), ``cop_speed``
        (sqrt(g l0)), ``cop_acc`` (g), as from :func:`slipfit.fits.report.model_curves`.
    legs : two leg names (columns).
    scale : Scale, optional
        Converts to m, m/s, m/s^2; without it the non-dimensional units are drawn.
    """
    if scale is not None:
        f = (scale.factor("length"), scale.factor("speed"), scale.factor("acceleration"))
        units = ("m", "m/s", "m/s$^2$")
    else:
        f = (1.0, 1.0, 1.0)
        units = ("$l_0$", r"$\sqrt{g l_0}$", "$g$")
    rows = (("cop", "COP - COP(TD)"), ("cop_speed", "COP speed"), ("cop_acc", "COP acceleration"))
    fig, axes = plt.subplots(3, len(legs), figsize=(5.2 * len(legs), 8), squeeze=False, sharex=True)
    for j, leg in enumerate(legs):
        for i, (col, name) in enumerate(rows):
            ax = axes[i, j]
            for model, per_leg in curves.items():
                c = per_leg.get(leg)
                if c is not None:
                    ax.plot(c["s"], np.asarray(c[col]) * f[i], lw=1.4, label=f"{model} model")
            ax.axhline(0, color="0.6", lw=0.6)
            ax.set_ylabel(f"{name} [{units[i]}]")
            if i == 0:
                ax.set_title(f"leg {leg}: COP (forward) over stance", fontsize=10)
            ax.legend(fontsize=8)
        axes[-1, j].set_xlabel("normalised stance time t / t$_{LO}$ [-] (0 = touchdown)")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def _error_axis(ax, values: np.ndarray) -> None:
    top = float(np.nanmax(values)) if np.isfinite(values).any() else GOOD_ERROR_PCT
    if top > 20 * GOOD_ERROR_PCT:
        ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(0, max(1.3 * top, 1.5 * GOOD_ERROR_PCT))


def plot_subject_errors(table: Any, path: str | Path | None = None, title: str | None = None):
    """Grouped bars of |relative error| (%) per target, one bar per model, with the 10 % line.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows: models; columns: targets (``output.leg``); values |error| in % (NaN: none).
    """
    models, targets = list(table.index), list(table.columns)
    vals = table.to_numpy(dtype=float)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(targets) * max(1, len(models)) + 2.5), 4.6))
    width = 0.8 / max(1, len(models))
    x = np.arange(len(targets))
    for k, model in enumerate(models):
        bars = ax.bar(x - 0.4 + width * (k + 0.5), np.nan_to_num(vals[k], nan=0.0), width,
                      label=model)
        ax.bar_label(bars, labels=["-" if not np.isfinite(v) else f"{v:.2g}" for v in vals[k]],
                     fontsize=6, padding=1)
    ax.axhline(GOOD_ERROR_PCT, color="r", lw=1.0, ls="--", label=f"{GOOD_ERROR_PCT:g} %")
    ax.set_xticks(x, targets, rotation=50, ha="right")
    ax.set_ylabel("|relative error| [%]")
    _error_axis(ax, vals)
    ax.legend(fontsize=8, title="model", title_fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


#: Colour classes of the error heatmap (|relative error|, %): each boundary a labelled tick of
#: the colour bar, so the 10 % line reads as 10 %; green below GOOD_ERROR_PCT, red above.
HEATMAP_BOUNDS_PCT = (0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)


def plot_error_heatmap(table: Any, path: str | Path | None = None, title: str | None = None):
    """|relative error| (%) of every fit (rows) and target (columns) in the colour classes
    :data:`HEATMAP_BOUNDS_PCT` (one colour per class, every boundary a labelled tick; the last
    class is open, "> 100"); green below 10 %, red above, grey where there is no value (a failed
    fit or a target it lacks).  Each cell also prints its value.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows: fit labels; columns: targets (``output.leg``); values |error| in %.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap

    vals = table.to_numpy(dtype=float)
    bounds = list(HEATMAP_BOUNDS_PCT)
    top = float(np.nanmax(vals)) if np.isfinite(vals).any() else 0.0
    bounds.append(max(2 * bounds[-1], top * 1.01))  # the open class "> 100 %"
    good = sum(b < GOOD_ERROR_PCT for b in bounds[:-1])  # classes below the 10 % line
    greens = plt.get_cmap("Greens_r")(np.linspace(0.15, 0.6, good))
    reds = plt.get_cmap("Reds")(np.linspace(0.35, 0.9, len(bounds) - 1 - good))
    cmap = ListedColormap(np.vstack([greens, reds]))
    norm = BoundaryNorm(bounds, cmap.N)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.75 * vals.shape[1] + 3.5),
                                    max(2.8, 0.42 * vals.shape[0] + 2.0)))
    ax.set_facecolor("0.85")
    m = ax.imshow(np.ma.masked_invalid(vals), cmap=cmap, norm=norm, aspect="auto")
    for (i, j), v in np.ndenumerate(vals):
        ax.text(j, i, "-" if not np.isfinite(v) else f"{v:.3g}", ha="center", va="center", fontsize=7)
    cb = fig.colorbar(m, ax=ax, label="|relative error| [%] (classes)",
                      spacing="uniform", ticks=bounds[:-1])
    cb.ax.set_yticklabels([f"{b:g}" for b in bounds[:-1]])
    cb.ax.axhline(GOOD_ERROR_PCT, color="k", lw=1.6)
    ax.set_xticks(range(vals.shape[1]), list(table.columns), rotation=50, ha="right")
    ax.set_yticks(range(vals.shape[0]), list(table.index))
    ax.set_xlabel("target (output.leg)")
    ax.set_ylabel("fit (subject / model)")
    ax.set_title(title or f"|relative error| per fit and target (black line on the colour bar: "
                          f"{GOOD_ERROR_PCT:g} %)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def save_figure(fig, path: str | Path | None):
    """Save ``fig`` to ``path`` (PNG, 100 dpi) and close it, returning the Path; or, without a
    path, return the Figure."""
    if path is not None:
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return Path(path)
    return fig


# ---------------------------------------------------------------------- solution map
#: Axis label (mathtext), unit label and display factor of each map quantity.
AXIS_LABELS: dict[str, tuple[str, str, float]] = {
    "k": (r"relative leg stiffness $\tilde{k} = k\,l_0/(m g)$", "-", 1.0),
    "k_nl": (r"Duffing stiffness $\tilde{k}_{nl}$", "-", 1.0),
    "td_angle": (r"touchdown angle $\theta_{td}$", "deg", 180.0 / math.pi),
    "d": ("tan-law COP displacement $d$", "$l_0$", 1.0),
    "n_gamma": (r"tan-law shape $n_\gamma$ ($\gamma = 2\pi/(n_\gamma d)$)", "-", 1.0),
    "mu": (r"$\Omega_2$ slope $\mu$", "$l_0$/rad", 1.0),
    "u_td": (r"$\Omega_1$ COP speed at touchdown $u_{td}$", r"$\sqrt{g l_0}$", 1.0),
    "rho": (r"VBLA ratio $\rho$", "-", 1.0),
    "apex_speed": ("apex speed $v_a$", r"$\sqrt{g l_0}$", 1.0),
    "energy": (r"energy $\tilde{E}$", "$m g l_0$", 1.0),
}

_OUTPUT_LABELS = {"speed": "walking speed", "apex_speed": "apex speed", "stance_time": "stance time",
                  "step_length": "step length", "step_time": "step time",
                  "single_support": "single support", "double_support": "double support",
                  "peak_fy": "peak vertical GRF", "cop_displacement": "COP displacement",
                  ERROR_OUTPUT: "mean |error| over the targets"}

def _is_geometric(v: np.ndarray) -> bool:
    """Positive values with a constant ratio (a log-spaced grid)."""
    return bool(np.all(v > 0) and np.allclose(np.diff(np.log(v)), np.log(v[1] / v[0]), rtol=1e-6))


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around grid values (midpoints; geometric for geometric grids)."""
    if v.size == 1:
        return np.array([v[0] * 0.95, v[0] * 1.05]) if v[0] else np.array([-0.5, 0.5])
    geo = _is_geometric(v)
    w = np.log(v) if geo else v
    mid = (w[1:] + w[:-1]) / 2
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return np.exp(e) if geo else e


def axis_label(name: str) -> tuple[str, float]:
    """Axis label with unit, and the display factor (rad -> deg) of map quantity ``name``."""
    base, _, leg = name.partition(".")
    text, unit, f = AXIS_LABELS.get(base, (base, "-", 1.0))
    return f"{text}{' of leg ' + leg if leg else ''} [{unit}]", f


def output_label(name: str, df: pd.DataFrame) -> tuple[str, str]:
    """Colour-bar label and the column to draw (SI where available) of ``name``."""
    units = df.attrs.get("units", {}).get(name, {})
    col = f"{name}_si" if f"{name}_si" in df and units.get("si") else name
    unit = units.get("si") if col.endswith("_si") else units.get("nondim", "")
    text = _OUTPUT_LABELS.get(name, name.replace("_", " "))
    per_leg = name in OUTPUT_KINDS and OUTPUT_KINDS[name][1]
    if per_leg:
        text += f" ({df.attrs.get('leg')})"
    return f"{text} [{unit}]", col


def plot_solution_map(df: pd.DataFrame, path: str | Path | None = None, *,
                      outputs: Sequence[str] | None = None, title: str | None = None):
    """Draw a :func:`solution_map` DataFrame: one panel per output, cells coloured by the output
    where a periodic gait was found, grey crosses where none was, a star at the case's own point.

    Returns the saved path (``path`` given) or the Figure.
    """
    from matplotlib.lines import Line2D

    xn, yn = df.attrs["x"], df.attrs["y"]
    outputs = list(outputs or df.attrs.get("outputs", ["speed"]))
    xv = np.sort(df[xn].unique())
    yv = np.sort(df[yn].unique())
    xl, xf = axis_label(xn)
    yl, yf = axis_label(yn)
    fig, axes = plt.subplots(1, len(outputs), figsize=(5.6 * len(outputs), 4.6), squeeze=False)
    for ax, name in zip(axes[0], outputs):
        label, col = output_label(name, df)
        Z = np.full((yv.size, xv.size), np.nan)
        for _, r in df.iterrows():
            if r["solved"]:
                Z[np.searchsorted(yv, r[yn]), np.searchsorted(xv, r[xn])] = r[col]
        ax.set_facecolor("0.88")
        cmap = "viridis" if name != ERROR_OUTPUT else "YlOrRd"
        if np.isfinite(Z).any():
            m = ax.pcolormesh(_edges(xv) * xf, _edges(yv) * yf, Z, cmap=cmap, shading="flat")
            fig.colorbar(m, ax=ax, label=label)
            for (jj, ii), z in np.ndenumerate(Z):
                if np.isfinite(z):
                    dark = (m.norm(z) < 0.6) if name != ERROR_OUTPUT else (m.norm(z) > 0.7)
                    ax.text(xv[ii] * xf, yv[jj] * yf, f"{z:.3g}", ha="center", va="center",
                            fontsize=7, color="w" if dark else "k")
        bad = df[~df["solved"] & (df["status"] != SKIPPED)]
        ax.plot(bad[xn] * xf, bad[yn] * yf, "x", color="0.35", ms=9, mew=1.5, ls="none")
        skip = df[df["status"] == SKIPPED]
        ax.plot(skip[xn] * xf, skip[yn] * yf, "o", mfc="none", color="0.35", ms=8, ls="none")
        cx, cy = df.attrs.get("case_point", (None, None))
        if cx is not None:
            ax.plot(cx * xf, cy * yf, "*", color="red", ms=14, mec="k")
        if xv.size > 2 and _is_geometric(xv):
            ax.set_xscale("log")
            ax.minorticks_off()
        ax.set_xticks(xv * xf, [f"{v * xf:.3g}" for v in xv])
        ax.set_yticks(yv * yf, [f"{v * yf:.3g}" for v in yv])
        ax.set_xlim(_edges(xv)[[0, -1]] * xf)
        ax.set_ylim(_edges(yv)[[0, -1]] * yf)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(label.split(" [")[0])
    handles = [Line2D([], [], marker="x", color="0.35", mew=1.5, ls="none",
                      label="no periodic gait found"),
               Line2D([], [], marker="*", color="red", mec="k", ms=12, ls="none",
                      label="case / fitted values")]
    if (df["status"] == SKIPPED).any():
        handles.insert(1, Line2D([], [], marker="o", mfc="none", color="0.35", ls="none",
                                 label="not attempted (time budget)"))
    n_ok = int(df["solved"].sum())
    gq = str(df.attrs.get("gait_quantity", "gait value")).replace("_", " ")
    how = f"{gq} free, kept closest to the case's" if df.attrs.get("gait_free") else f"{gq} fixed"
    fig.suptitle((title + ": " if title else "") + f"periodic gaits at {n_ok}/{len(df)} grid "
                 f"points ({how})", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    return save_figure(fig, path)


def plot_stability_map(df: pd.DataFrame, path: str | Path | None = None, *,
                       title: str | None = None):
    """Thesis Fig. 3.9 from a :func:`solution_map` DataFrame with ``stability=True``: left,
    every grid point marked periodic-and-stable (blue), periodic-but-unstable (coloured by the
    largest |eigenvalue| of the apex return map, log scale) or no periodic gait found (grey x);
    right, the walking speed of the periodic points.  Returns the saved path or the Figure."""
    from matplotlib.colors import LogNorm
    from matplotlib.lines import Line2D

    xn, yn = df.attrs["x"], df.attrs["y"]
    xl, xf = axis_label(xn)
    yl, yf = axis_label(yn)
    ok = df["solved"].astype(bool)
    stable = ok & (df["stable"] == True)  # noqa: E712 - object column (None where unsolved)
    unstable = ok & ~stable
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11.5, 4.8))
    ms = max(6.0, 2400.0 / max(len(df), 1))
    a1.plot(df.loc[~ok, xn] * xf, df.loc[~ok, yn] * yf, "x", color="0.65", ms=ms ** 0.5, ls="none")
    a1.scatter(df.loc[stable, xn] * xf, df.loc[stable, yn] * yf, s=ms, c="tab:blue", marker="s")
    if unstable.any():
        eig = df.loc[unstable, "max_abs_eig"].astype(float).clip(lower=1.0 + 1e-9)
        sc = a1.scatter(df.loc[unstable, xn] * xf, df.loc[unstable, yn] * yf, s=ms, c=eig,
                        cmap="autumn_r", norm=LogNorm(vmin=1.0, vmax=max(float(eig.max()), 1.01)),
                        marker="s")
        fig.colorbar(sc, ax=a1, label="unstable: max |eigenvalue| of the apex return map")
    a1.set_title(f"periodic {int(ok.sum())}/{len(df)}, stable {int(stable.sum())}")
    a1.legend(handles=[Line2D([], [], marker="s", color="tab:blue", ls="none", label="stable"),
                       Line2D([], [], marker="s", color="orange", ls="none", label="unstable"),
                       Line2D([], [], marker="x", color="0.65", ls="none",
                              label="no periodic gait found")], fontsize=8, loc="upper right")
    label, col = output_label("speed", df) if "speed" in df else ("speed", "speed")
    if ok.any() and col in df:
        sc2 = a2.scatter(df.loc[ok, xn] * xf, df.loc[ok, yn] * yf, s=ms, c=df.loc[ok, col],
                         cmap="viridis", marker="s")
        fig.colorbar(sc2, ax=a2, label=label)
    a2.set_title("walking speed")
    for ax in (a1, a2):
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_xlim(_edges(np.sort(df[xn].unique()))[[0, -1]] * xf)
        ax.set_ylim(_edges(np.sort(df[yn].unique()))[[0, -1]] * yf)
    gq = str(df.attrs.get("gait_quantity", "gait value")).replace("_", " ")
    fig.suptitle((title + ": " if title else "") + f"solution map ({gq} fixed)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
