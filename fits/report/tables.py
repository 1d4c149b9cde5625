"""The report's tables: errors per fit and target, per-model summaries beside the thesis, the
re-simulated curves of a fit and how far its stored events are from the re-simulation's."""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from slipfit.models.simulate import Gait
from slipfit.models.simulate import event_mismatch as gait_event_mismatch

from ..cohort.cv import BASELINES, CV_TARGETS, OTHER_LEG
from ..cohort.store import StoredFit
from ..fitting.metrics import SPATIOTEMPORAL_OUTPUTS, median_and_share

_CURVE_SAMPLES = 401


def model_curves(gait: Gait, legs: Sequence[str] | None = None,
                 samples: int = _CURVE_SAMPLES) -> dict[str, pd.DataFrame]:
    """One stance per leg of a (re-simulated) gait, as the report's figures draw it.

    Returns ``{leg: DataFrame}`` with columns ``t`` (time from touchdown, sqrt(l0/g); the last
    sample is lift-off, so ``t.iloc[-1]`` is the stance time), ``s`` = t / t_LO, ``fx``, ``fy``
    (body weights), ``cop`` = p - p(TD) (l0), ``cop_speed`` (sqrt(g l0)) and ``cop_acc``
    (d cop_speed / dt in g, by central differences on ``samples`` uniform points in time, so
    unevenly spaced solver samples do not amplify noise).
    """
    out = {}
    for leg in legs or gait.config.legs:
        g = gait.grf(leg)
        t = g["t"].to_numpy()
        tu = np.linspace(t[0], t[-1], samples)
        df = pd.DataFrame({"t": t, "s": t / t[-1], "fx": g["fx"].to_numpy(), "fy": g["fy"].to_numpy(),
                           "cop": g["cop"].to_numpy(), "cop_speed": g["cop_speed"].to_numpy()})
        acc = np.gradient(np.interp(tu, t, df["cop_speed"].to_numpy()), tu)
        df["cop_acc"] = np.interp(t, tu, acc)
        out[leg] = df
    return out


def event_mismatch(fit: Mapping[str, Any], gait: Gait) -> float:
    """Largest |difference| of time and COP position between the stored events and the
    re-simulation's (matched in order by leg and kind; inf if one is missing)."""
    sim = [e for e in gait.events if e["t"] <= gait.stride_time() + 1e-9]
    return gait_event_mismatch(fit.get("events") or [], sim)


def _flat_errors(errors: Mapping[str, Any] | None) -> dict[str, float]:
    out = {}
    for name, row in (errors or {}).items():
        items = row.items() if isinstance(row, Mapping) else [(None, row)]
        for leg, v in items:
            if isinstance(v, (int, float)) and math.isfinite(v):
                out[f"{name}.{leg}" if leg else name] = abs(float(v))
    return out


def error_table(fits: Sequence[StoredFit]) -> pd.DataFrame:
    """|relative error| (%) of every fit (rows, ``label``) and target (columns, ``output.leg``);
    NaN where a fit has no value (failed fits keep their row).  Taken from the fit's
    ``errors_pct``, else from the ``err.<output>.<leg>`` columns of its results.csv row."""
    rows = {}
    for f in fits:
        e = _flat_errors((f.data or {}).get("errors_pct"))
        if not e and f.row:
            e = {k[4:]: abs(float(v)) for k, v in f.row.items()
                 if k.startswith("err.") and isinstance(v, (int, float)) and math.isfinite(v)}
        rows[f.label] = e
    df = pd.DataFrame.from_dict(rows, orient="index")
    df = df.reindex(index=[f.label for f in fits])
    legs: list[str] = []
    for f in fits:
        for leg in ((f.data or {}).get("subject") or {}).get("legs") or []:
            if leg not in legs:
                legs.append(leg)
    return df[sorted(df.columns, key=lambda c: _target_order(c, legs))] if len(df.columns) else df


def _target_order(col: str, legs: Sequence[str] = ()) -> tuple:
    """Sort key of a target column: the thesis' six first, then by name, legs in store order."""
    name, _, leg = col.partition(".")
    rank = SPATIOTEMPORAL_OUTPUTS.index(name) if name in SPATIOTEMPORAL_OUTPUTS else 99
    return rank, name, legs.index(leg) if leg in legs else len(legs), leg


def _six(f: StoredFit) -> list[float] | None:
    es = ((f.data or {}).get("err_sim") or {}).get("errors")
    return [abs(float(v)) for v in es] if es else None


def error_summary(fits: Sequence[StoredFit], summary: Mapping[str, Any] | None = None,
                  table: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per model variant: fits, solved, median |error| and share below 10 % over all targets of
    the solved fits, and over the thesis' six spatio-temporal errors (Err_sim, sec. 4.3.1);
    with the thesis' median and share from ``summary`` (``summary.json``) where it names them.
    ``table``: :func:`error_table` of ``fits`` if already built."""
    table = error_table(fits) if table is None else table
    out = []
    for model in sorted({f.model for f in fits}):
        fm = [f for f in fits if f.model == model]
        ok = [f for f in fm if f.status == "solved"]
        vals = table.loc[[f.label for f in ok]].to_numpy(dtype=float).ravel() if ok else []
        med, share, n = median_and_share(vals)
        six = [v for f in ok for v in (_six(f) or [])]
        med6, share6, n6 = median_and_share(six)
        row = {"model": model, "fits": len(fm), "solved": len(ok), "errors": n,
               "median_pct": med, "share_below_10": share,
               "errsim_errors": n6, "errsim_median_pct": med6, "errsim_share_below_10": share6}
        row.update(thesis_values(summary, model))
        out.append(row)
    return pd.DataFrame(out)


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (lists of scalars kept as text)."""
    out: dict[str, Any] = {}
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(obj, list) and obj and all(isinstance(x, Mapping) for x in obj):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = obj
    return out


def _variant_summary(summary: Mapping[str, Any] | None, model: str) -> Mapping[str, Any] | None:
    v = ((summary or {}).get("variants") or {}).get(model) if isinstance(summary, Mapping) else None
    return v if isinstance(v, Mapping) else None


def thesis_values(summary: Mapping[str, Any] | None, model: str) -> dict[str, Any]:
    """The thesis' Err_sim median and share below 10 % for ``model`` from ``summary.json``.

    The batch layer's layout (``variants.<model>.errors.thesis_sim_all`` and
    ``thesis_sim_same_subjects``, each with ``median_pct`` and ``share_below_10``; the thesis
    table in ``thesis_tables.sim``) is read directly; otherwise any numeric key naming the
    model, "thesis" and "median" or "share" is used.  Empty without such values.
    """
    v = _variant_summary(summary, model)
    if v is not None and isinstance(v.get("errors"), Mapping):
        out: dict[str, Any] = {}
        e = v["errors"]
        for key, prefix in (("thesis_sim_all", "thesis"), ("thesis_sim_same_subjects", "thesis_same")):
            part = e.get(key) if isinstance(e.get(key), Mapping) else {}
            if part.get("median_pct") is not None:
                out[f"{prefix}_median_pct"] = float(part["median_pct"])
                out[f"{prefix}_share_below_10"] = _num(part.get("share_below_10"))
        tables = v.get("thesis_tables")
        table = tables.get("sim") if isinstance(tables, Mapping) else None
        if out and table:
            out["thesis_table"] = f"{table} ({v.get('thesis_law', model)})"
        return out
    return {}


def thesis_subject_sum(summary: Mapping[str, Any] | None, model: str, subject_id: str) -> float | None:
    """The thesis' Err_sim sum (%) of one subject from ``summary.json`` (None if absent)."""
    v = _variant_summary(summary, model)
    for p in (v or {}).get("per_subject") or []:
        if isinstance(p, Mapping) and str(p.get("subject_id")) == subject_id:
            return _num(p.get("thesis_sim_sum_pct"))
    return None


def _num(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


# ---------------------------------------------------------------------- cross-validation
#: Rows of the report's lead table: (label, part of a cv_summary variant block, errors subset);
#: ``{mode}`` and ``{baseline}`` are the summary's.
_CV_ROWS = (("predictive ({mode} CV), every held-out value", "predictive", "all"),
            ("predictive ({mode} CV), the thesis' six spatio-temporal values", "predictive", "six"),
            ("fitted (the ordinary fit), the same values", "fitted", "all"),
            ("fitted, the six", "fitted", "six"),
            ("no-model baseline: {baseline}", None, "all"),
            ("predictive, only the subjects whose data agree with themselves", "predictive", "data_agree"),
            ("no-model baseline, the same subjects", None, "data_agree"))


def cv_lead_table(cv_summary: Mapping[str, Any]) -> pd.DataFrame:
    """The report's first table: per model variant, the predictive (CV) error, the fitted error,
    the no-model baseline (the summary's: the other leg's or the other trial's value) and the
    thesis' Err_sim (Table 4.5/4.6), each as median |error| (%), share below 10 % and n solved /
    attempted (a CV fit or prediction not solved is a miss, counted)."""
    rows = []
    mode = cv_summary.get("mode", CV_TARGETS)
    baseline = cv_summary.get("baseline", OTHER_LEG)
    what = cv_summary.get("baseline_what", BASELINES[baseline])
    for variant, v in (cv_summary.get("variants") or {}).items():
        for label, part, subset in _CV_ROWS:
            if subset not in v:  # e.g. no subject's data contradict themselves
                continue
            s = (v.get(subset) or {}).get(part or baseline) or {}
            rows.append({"model": variant, "error": label.format(mode=mode, baseline=what),
                         "median_pct": _num(s.get("median_pct")),
                         "share_below_10": _num(s.get("share_below_10")),
                         "solved / attempted": f"{s.get('n_solved', 0)}/{s.get('n_attempted', 0)}"})
        th = v.get("thesis") or {}
        for key, label in (("all", f"thesis {th.get('table', '')} Err_sim (fitted), all its subjects"),
                           ("same_subjects", f"thesis {th.get('table', '')} Err_sim, this cohort's subjects")):
            s = th.get(key)
            if s:
                rows.append({"model": variant, "error": label, "median_pct": _num(s.get("median_pct")),
                             "share_below_10": _num(s.get("share_below_10")),
                             "solved / attempted": f"{s.get('n_attempted', 0)} values"})
    return pd.DataFrame(rows, columns=["model", "error", "median_pct", "share_below_10", "solved / attempted"])


def dof_table(fits: Sequence[StoredFit], cv_summary: Mapping[str, Any] | None = None) -> pd.DataFrame:
    """Each fit's free quantities against its independent data (the fit's ``dof`` record: free
    quantities less those the periodicity fixes, targets and curve data), and with CV results
    the independent data of its CV fits."""
    rows = []
    for f in fits:
        dof = (f.data or {}).get("dof") or {}
        cvd = (((cv_summary or {}).get("variants") or {}).get(f.model) or {}).get("dof", {}).get(f.subject_id) or {}
        row = {"fit": f.label, "free": len(dof.get("free") or []) if dof else None,
               "fixed by periodicity": len(dof.get("fixed_by_periodicity") or []) if dof else None,
               "effective unknowns": dof.get("n_effective_unknowns"),
               "independent data": dof.get("n_data"), "over-determined": dof.get("overdetermined")}
        if cv_summary is not None:
            row["CV fits: data"] = ",".join(str(n) for n in cvd.get("cv_n_data") or []) or None
            row["CV fits not over-determined"] = cvd.get("cv_not_overdetermined")
        rows.append(row)
    return pd.DataFrame(rows)
