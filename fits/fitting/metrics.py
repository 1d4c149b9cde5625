"""Fit metrics of the thesis (SPEC section 7), so results compare with its tables.

- :func:`relative_error`: 100 (model - data) / data (eq. 3.13-3.16), signed or absolute.
- :func:`errors_table`: those errors for every target, ``{output: {leg: %}}``.
- :func:`adjusted_r2`: max(0, 1 - SSE/SST) * max(0, 1 - |t_model - t_data| / t_data) of a GRF or
  power curve on normalised stance time (eq. 3.12, 4.7).
- :func:`err_sim_summary`: median and share below 10 % of the six spatio-temporal errors (step
  length per leading leg, single support per leg, double support per leading leg) over a cohort,
  plus Err_sim per subject (the sum of its six errors, sec. 4.3.1).
- :func:`symmetry_ratio`, :func:`symmetry_ratios`: r = legs[0] / legs[1] and r_model / r_data
  (Table 4.7).

All functions are unit-agnostic: relative errors and ratios need model and data in the SAME units
(both SI or both non-dimensional) but do not care which.
"""
from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from slipfit.models.outputs import thesis_targets

#: The thesis' six spatio-temporal errors: these outputs, both legs each (sec. 4.3.1, Tab. 4.3-4.6).
SPATIOTEMPORAL_OUTPUTS: tuple[str, ...] = tuple(s.name for s in thesis_targets())

DEFAULT_GRID_POINTS = 101


# ---------------------------------------------------------------------- relative errors
def relative_error(model: float, data: float, absolute: bool = False) -> float:
    """100 * (model - data) / data in %; |.| if ``absolute``.  NaN when data is 0 or not finite."""
    model, data = float(model), float(data)
    if data == 0 or not math.isfinite(data) or not math.isfinite(model):
        return math.nan
    e = 100.0 * (model - data) / data
    return abs(e) if absolute else e


def abs_relative_error(model: float, data: float) -> float:
    """|100 * (model - data) / data| in % (as the thesis tables report)."""
    return relative_error(model, data, absolute=True)


def errors_table(model_outputs: Mapping[str, Any], targets: Mapping[str, Any],
                 absolute: bool = False, missing: str = "raise") -> dict[str, Any]:
    """Relative errors of every target: ``{output: {leg: %}}`` (per-gait outputs: ``{output: %}``).

    Parameters
    ----------
    model_outputs : mapping
        Model outputs, ``{name: {leg: value} or value}`` (SPEC section 6), in the targets' units.
    targets : mapping
        Data values with the same naming and keying (e.g. ``Subject.targets`` against
        ``RESULT["outputs_si"]``, or ``Subject.nondimensional_targets()`` against
        ``RESULT["outputs"]``).
    absolute : bool
        Report |error| (the thesis' tables) instead of the signed error.
    missing : {"raise", "skip"}
        What to do with a target the model outputs lack (output or leg).
    """
    if missing not in ("raise", "skip"):
        raise ValueError(f"missing = {missing!r}; choose 'raise' or 'skip'")
    out: dict[str, Any] = {}
    for name, data in targets.items():
        if name not in model_outputs:
            if missing == "raise":
                raise ValueError(f"model outputs lack {name!r} (targets have it)")
            continue
        model = model_outputs[name]
        if isinstance(data, Mapping):
            if not isinstance(model, Mapping):
                raise ValueError(f"output {name!r} is per leg in the targets but not in the model outputs")
            row = {}
            for leg, d in data.items():
                if leg not in model:
                    if missing == "raise":
                        raise ValueError(f"model outputs lack {name}.{leg}")
                    continue
                row[leg] = relative_error(model[leg], d, absolute)
            out[name] = row
        else:
            if isinstance(model, Mapping):
                raise ValueError(f"output {name!r} is per gait in the targets but per leg in the model outputs")
            out[name] = relative_error(model, data, absolute)
    return out


# ---------------------------------------------------------------------- curves
def normalised_time(t: Sequence[float]) -> np.ndarray:
    """Stance time normalised to [0, 1]: t / t_LO, with t counted from touchdown (t_LO = t[-1])."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0) or t[-1] <= 0:
        raise ValueError("t must be a strictly increasing finite 1-D array ending after touchdown")
    return t / t[-1]


def resample_curve(s: Sequence[float] | None, y: Sequence[float],
                   grid: Sequence[float] | int = DEFAULT_GRID_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of a curve onto a normalised stance time grid.

    Parameters
    ----------
    s : array or None
        Normalised stance time of the samples (0 = touchdown, 1 = lift-off), strictly increasing;
        None means ``y`` is sampled uniformly from 0 to 1.
    y : array
        Curve values.
    grid : int or array
        Number of uniform grid points on [0, 1], or the grid itself.

    Returns ``(grid, values)``; grid points outside the samples' range take the end values.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.size < 2 or not np.all(np.isfinite(y)):
        raise ValueError("curve values must be a finite 1-D array of at least 2 samples")
    s = np.linspace(0.0, 1.0, y.size) if s is None else np.asarray(s, dtype=float)
    if s.shape != y.shape:
        raise ValueError(f"curve has {y.size} values but {s.size} time samples")
    if not np.all(np.isfinite(s)) or np.any(np.diff(s) <= 0):
        raise ValueError("normalised time must be finite and strictly increasing")
    g = np.linspace(0.0, 1.0, int(grid)) if np.isscalar(grid) else np.asarray(grid, dtype=float)
    return g, np.interp(g, s, y)


def adjusted_r2(model_curve: Sequence[float], data_curve: Sequence[float],
                t_model: float | None = None, t_data: float | None = None, *,
                s_model: Sequence[float] | None = None, s_data: Sequence[float] | None = None,
                grid: Sequence[float] | int = DEFAULT_GRID_POINTS) -> dict[str, Any]:
    """Adjusted R^2 of a model curve against a data curve (SPEC section 7, eq. 3.12 / 4.7).

    ``r2 = max(0, 1 - SSE/SST) * max(0, 1 - |t_model - t_data| / t_data)`` with SSE = sum (model -
    data)^2 and SST = sum (data - mean data)^2 on a common normalised stance time grid, and
    t_* the stance durations (any one time unit).  Without both times (curves given only on a
    % gait-cycle axis) the time factor is dropped and the result says so.

    Curves of equal length with no ``s_*`` are compared sample by sample; otherwise both are
    resampled (:func:`resample_curve`) onto ``grid`` (``s_*`` default: uniform on [0, 1]).

    Returns ``{"r2", "fit_factor", "time_factor" (None if dropped), "time_factor_applied",
    "n_points", "note"}``.
    """
    m = np.asarray(model_curve, dtype=float)
    d = np.asarray(data_curve, dtype=float)
    if m.size == d.size and s_model is None and s_data is None:
        if m.ndim != 1 or m.size < 2 or not (np.all(np.isfinite(m)) and np.all(np.isfinite(d))):
            raise ValueError("curves must be finite 1-D arrays of at least 2 samples")
    else:
        _, m = resample_curve(s_model, m, grid)
        _, d = resample_curve(s_data, d, grid)
    sse = float(np.sum((m - d) ** 2))
    sst = float(np.sum((d - d.mean()) ** 2))
    if sst > 0:
        fit = max(0.0, 1.0 - sse / sst)
    else:
        fit = 1.0 if sse == 0 else 0.0
    if (t_model is None) != (t_data is None):
        raise ValueError("give both t_model and t_data (stance durations) or neither")
    if t_model is None:
        return {"r2": fit, "fit_factor": fit, "time_factor": None, "time_factor_applied": False,
                "n_points": int(d.size),
                "note": "no stance durations (curve on a % gait-cycle axis): time factor dropped, "
                        "r2 is max(0, 1 - SSE/SST) alone"}
    t_model, t_data = float(t_model), float(t_data)
    if not (math.isfinite(t_model) and math.isfinite(t_data)) or t_data <= 0 or t_model < 0:
        raise ValueError(f"stance durations must be finite, t_data > 0: t_model={t_model!r}, t_data={t_data!r}")
    tf = max(0.0, 1.0 - abs(t_model - t_data) / t_data)
    return {"r2": fit * tf, "fit_factor": fit, "time_factor": tf, "time_factor_applied": True,
            "n_points": int(d.size), "note": "max(0, 1 - SSE/SST) * max(0, 1 - |dt|/t_data)"}


# ---------------------------------------------------------------------- cohort summary
def spatiotemporal_errors(table: Mapping[str, Any], legs: Sequence[str],
                          outputs: Sequence[str] = SPATIOTEMPORAL_OUTPUTS) -> list[float]:
    """The |errors| (%) of ``outputs`` x ``legs`` from one errors table, in that order."""
    vals = []
    for name in outputs:
        if name not in table or not isinstance(table[name], Mapping):
            raise ValueError(f"errors table lacks per-leg {name!r}")
        for leg in legs:
            if leg not in table[name]:
                raise ValueError(f"errors table lacks {name}.{leg}")
            vals.append(abs(float(table[name][leg])))
    return vals


#: A "good" error is strictly below this, % (the thesis data README, Tables 4.3-4.6).
GOOD_ERROR_PCT = 10.0


def median_and_share(values: Iterable[float], threshold_pct: float = GOOD_ERROR_PCT
                     ) -> tuple[float, float, int]:
    """``(median, share strictly below threshold_pct, n)`` of the finite ``values`` (|errors| in
    %); ``(nan, nan, 0)`` when there are none."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan, 0
    return float(np.median(v)), float(np.mean(v < threshold_pct)), int(v.size)


def err_sim_summary(tables: Mapping[str, Mapping[str, Any]], legs: Sequence[str] = ("MP", "LP"),
                    threshold_pct: float = GOOD_ERROR_PCT,
                    outputs: Sequence[str] = SPATIOTEMPORAL_OUTPUTS) -> dict[str, Any]:
    """Err_sim summary over a cohort (sec. 4.3.1, Tab. 4.5/4.6).

    Parameters
    ----------
    tables : mapping
        ``{subject id: errors table}`` as from :func:`errors_table` (one solution per subject).
    legs : two leg names
    threshold_pct : float
        "Good" errors are strictly below this (the thesis data README uses 10 %).
    outputs : names
        The per-leg outputs pooled; default the six spatio-temporal errors.

    Returns ``{"median_pct", "share_below", "threshold_pct", "n_errors",
    "per_subject_sum_pct": {id: Err_sim}, "per_subject": {id: [errors]}}`` (|errors| in %).
    NaN errors (e.g. a subject without a solution) are kept and make the median NaN: drop the
    subject first if that is intended.
    """
    per_subject = {sid: spatiotemporal_errors(t, legs, outputs) for sid, t in tables.items()}
    pooled = np.array([v for vals in per_subject.values() for v in vals], dtype=float)
    if pooled.size == 0:
        raise ValueError("no errors to summarise")
    return {
        "median_pct": float(np.median(pooled)),
        "share_below": float(np.mean(pooled < threshold_pct)),
        "threshold_pct": float(threshold_pct),
        "n_errors": int(pooled.size),
        "per_subject_sum_pct": {sid: float(np.sum(v)) for sid, v in per_subject.items()},
        "per_subject": per_subject,
    }


# ---------------------------------------------------------------------- symmetry
def symmetry_ratio(values: Mapping[str, float], legs: Sequence[str]) -> float:
    """r = values[legs[0]] / values[legs[1]] (e.g. MP / LP)."""
    a, b = legs
    if a not in values or b not in values:
        raise ValueError(f"symmetry ratio needs both legs {list(legs)}, got {sorted(values)}")
    den = float(values[b])
    return math.nan if den == 0 else float(values[a]) / den


def _step_times(outputs: Mapping[str, Any]) -> Mapping[str, float] | None:
    if "step_time" in outputs:
        return outputs["step_time"]
    if "cadence" in outputs:
        return {leg: 60.0 / v for leg, v in outputs["cadence"].items()}
    if "step_frequency" in outputs:
        return {leg: 1.0 / v for leg, v in outputs["step_frequency"].items()}
    return None


def symmetry_ratios(model_outputs: Mapping[str, Any], data: Mapping[str, Any],
                    legs: Sequence[str] = ("MP", "LP"),
                    outputs: Sequence[str] = ("step_length", "step_time")) -> dict[str, dict[str, float]]:
    """Symmetry ratios of model and data and their quotient (Table 4.7: r_model / r_data).

    Ratios are unit-free, so model (non-dimensional) and data (SI) may mix.  ``step_time`` is
    taken from ``cadence`` (60 / cadence) or ``step_frequency`` (1 / f) where absent.

    Returns ``{output: {"model": r_model, "data": r_data, "ratio": r_model / r_data}}``.
    """
    out = {}
    for name in outputs:
        mv = _step_times(model_outputs) if name == "step_time" else model_outputs.get(name)
        dv = _step_times(data) if name == "step_time" else data.get(name)
        if mv is None or dv is None:
            raise ValueError(f"symmetry ratio of {name!r} needs it in both model outputs and data")
        rm, rd = symmetry_ratio(mv, legs), symmetry_ratio(dv, legs)
        out[name] = {"model": rm, "data": rd, "ratio": math.nan if rd == 0 else rm / rd}
    return out
