"""Leave-one-target-out cross-validation of a cohort's model variants (issue 12).

For every subject and every value of its fit's own target set (one per (target, leg), e.g. the
stroke omega2 variant: step_length, single_support, double_support and theta_td per leg, and the
walking speed), the subject is fitted again with that ONE value removed from its data (absent
from the objective and from every constraint: it is deleted from the subject before the fit is
configured), and the held-out value is predicted by the fitted gait's output (the output record
the fit itself uses, ``outputs_si``).  The CV fits are ordinary cohort tasks (model variant
``"<variant>/cv:<target>[.<leg>]"``, e.g. ``"omega2/cv:step_length.MP"``), so they share the
batch's workers, timeouts, store and resume.

- :func:`cv_tasks`: the CV tasks of a batch (one per subject x variant x held-out value).
- :func:`cv_table`: one row per held-out value: measured, CV prediction and |relative error|, the
  ordinary fit's value and error, and the no-model baseline ``other_leg`` (the other leg's
  measured value, per-leg targets only).  A CV fit that is not solved counts as a miss
  (error inf), never as absent.
- :func:`cv_summary`: per variant, median |error| and share below 10 % of the prediction, the
  fitted values and the baseline (with n solved / n attempted), the thesis' Table 4.5/4.6 numbers
  for the law, and each fit's degrees of freedom (``dof``).
- :func:`write_cv`: ``DIR/cv.csv`` and ``DIR/cv_summary.json``; :func:`headline`: one line.

Units: measured and predicted values in the subject's SI units (s, m, rad, m/s); errors in %.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from slipfit.models.laws import TD_ANGLE
from slipfit.models.plausibility import CONTRADICTION_WARNINGS
from slipfit.models.status import Status

from ..fitting.metrics import GOOD_ERROR_PCT, SPATIOTEMPORAL_OUTPUTS
from ..subjects.subject import Subject
from .batch import FitTask
from .store import CohortStore, now_iso, write_json_atomic
from .variants import subject_options

#: Cross-validation schemes of ``slipfit cohort --cv``: this module's, and each trial of a
#: participant predicted from the fit of another (:mod:`.cv_trials`).
CV_TARGETS = "leave-one-target-out"
CV_TRIALS = "leave-one-trial-out"
CV_MODES = (CV_TARGETS, CV_TRIALS)
#: The files each scheme writes into a cohort folder: (table, summary).
CV_FILES = {CV_TARGETS: ("cv.csv", "cv_summary.json"),
            CV_TRIALS: ("cv_trials.csv", "cv_trials_summary.json")}
#: Separator of a CV task's model variant: ``"<variant>/cv:<held-out label>"``.
CV_TAG = "/cv:"
#: The no-model baselines: a per-leg value's other leg, a trial's other trial (:mod:`.cv_trials`).
OTHER_LEG = "other_leg"
OTHER_TRIAL = "other_trial"
#: What each no-model baseline is (the summary's ``baseline_what``, the report's row label).
BASELINES = {OTHER_LEG: "the other leg's measured value (per-leg values)",
             OTHER_TRIAL: "the same participant's other trial's measured value"}
#: Target name of the walking speed in a fit's target set (per gait, no leg).
SPEED = "speed"
#: ``cv.csv`` columns, in order.
CV_COLUMNS = ("variant", "subject_id", "target", "leg", "measured", "predicted", "error_pct",
              "status", "reason", "fitted", "fitted_error_pct", "fitted_status", OTHER_LEG,
              f"{OTHER_LEG}_error_pct", "cv_model", "data_warnings")


def check_cv_mode(mode: str | None) -> str | None:
    """``mode`` when it is one of :data:`CV_MODES` (or None); ValueError naming it otherwise."""
    if mode is not None and mode not in CV_MODES:
        raise ValueError(f"--cv {mode!r}: unknown cross-validation; choose one of {list(CV_MODES)}")
    return mode


def cv_variant(variant: str, target: str, leg: str | None) -> str:
    """Model variant name of the CV fit of ``variant`` with ``target`` (of ``leg``) held out."""
    return f"{variant}{CV_TAG}{target}" + (f".{leg}" if leg else "")


def is_cv_variant(name: str) -> bool:
    """Whether a stored model variant is a CV fit (:func:`cv_variant`)."""
    return CV_TAG in str(name)


def split_cv_variant(name: str) -> tuple[str, str, str | None]:
    """``(variant, target, leg)`` of a CV variant name (ValueError when it is not one)."""
    base, sep, label = str(name).partition(CV_TAG)
    if not sep or not label:
        raise ValueError(f"{name!r} is not a cross-validation variant '<variant>{CV_TAG}<target>[.<leg>]'")
    target, _, leg = label.partition(".")
    return base, target, leg or None


# ---------------------------------------------------------------------- held-out values
def held_out_keys(subject: Subject, options: Mapping[str, Any]) -> list[tuple[str, str | None]]:
    """The (target, leg) values of the fit's own target set (leg None for the walking speed):
    the objective's target terms, built from ``options`` as :func:`slipfit.fits.fitting.fit.fit`
    does (cadence enters as ``step_frequency``), plus the walking speed when it is an equality."""
    from ..fitting.objective import FitObjective, walking_speed_of
    from ..fitting.options import resolve_config

    cfg = resolve_config(subject, options)
    obj = FitObjective.from_subject(subject, cfg.weights, cfg.targets, walking_speed=cfg.walking_speed)
    keys = list(obj.target_keys)
    if cfg.walking_speed == "equality" and walking_speed_of(subject) is not None:
        keys.append((SPEED, None))
    return keys


def _si_names(name: str) -> tuple[str, ...]:
    """The subject's SI target names that carry the objective's ``name`` (step_frequency comes
    from cadence, step_time or step_frequency)."""
    return ("cadence", "step_time", "step_frequency") if name == "step_frequency" else (name,)


def measured_value(subject: Subject, name: str, leg: str | None) -> float | None:
    """The subject's measured value of (name, leg) in its SI unit (cadence in steps/min for
    step_frequency), None when it has none."""
    if name == SPEED:
        v = subject.speed_mps or (subject.targets or {}).get(SPEED)
        return float(v) if v else None
    for src in _si_names(name):
        v = (subject.targets or {}).get(src)
        if isinstance(v, Mapping):
            v = v.get(leg)
        if v is not None:
            return float(v)
    return None


def _si_name(subject: Subject, name: str) -> str:
    """The SI output name the measured value of ``name`` is stated in (see :func:`measured_value`)."""
    for src in _si_names(name):
        if src in (subject.targets or {}):
            return src
    return name


def without_datum(subject: Subject, name: str, leg: str | None) -> Subject:
    """A copy of ``subject`` without the measured value (name, leg): deleted from ``targets`` and
    ``spread`` (and ``speed_mps`` for the walking speed); a held-out touchdown angle is also
    replaced in ``params`` (start values) by the parameter's default, so no start sits on it."""
    d = copy.deepcopy(subject.to_dict())
    targets, spread = d.get("targets") or {}, d.get("spread") or {}
    if name == SPEED:
        d["speed_mps"] = None
        targets.pop(SPEED, None)
        spread.pop(SPEED, None)
    else:
        for src in _si_names(name):
            for table in (targets, spread):
                v = table.get(src)
                if isinstance(v, dict):
                    v.pop(leg, None)
                    if not v:
                        table.pop(src)
                elif v is not None and leg is None:
                    table.pop(src)
        if name == "theta_td":
            td = (d.get("params") or {}).get("td_angle")
            if isinstance(td, dict) and leg in td:
                td[leg] = TD_ANGLE.default
            elif td is not None and not isinstance(td, dict):
                d["params"]["td_angle"] = {lg: (TD_ANGLE.default if lg == leg else td) for lg in subject.legs}
    d["targets"], d["spread"] = targets, spread or None
    return Subject.from_dict({k: v for k, v in d.items() if v is not None})


def cv_tasks(subjects: Sequence[Subject], models: Sequence[str], *, starts: int = 8, seed: int = 0,
             timeout_s: float | None = None, solve_options: Mapping[str, Any] | None = None,
             variants: Mapping[str, Mapping[str, Any]] | None = None) -> list[FitTask]:
    """The leave-one-target-out fits of a batch (leave-one-trial-out adds predictions instead,
    :mod:`.cv_trials`): for each variant, subject and held-out value (:func:`held_out_keys`
    of the ordinary fit's options), a fit of :func:`without_datum` with the variant's options for
    that reduced subject (same multistart seed as the ordinary fit; no identifiability; a walking
    speed equality becomes ``"off"`` when the speed is the held-out value).  ValueError naming the
    subject, variant and value when a reduced subject cannot be fitted."""
    from ..fitting.options import resolve_config

    out: list[FitTask] = []
    for variant in models:
        for s in subjects:
            base = subject_options(s, variant, starts=starts, seed=seed, identifiability=False,
                                   solve_options=solve_options, variants=variants)
            for name, leg in held_out_keys(s, base):
                reduced = without_datum(s, name, leg)
                opts = subject_options(reduced, variant, starts=starts, seed=seed, identifiability=False,
                                       solve_options=solve_options, variants=variants)
                opts["seed"] = base["seed"]
                if name == SPEED and opts.get("walking_speed") == "equality":
                    opts["walking_speed"] = "off"
                label = cv_variant(variant, name, leg)
                try:
                    resolve_config(reduced, opts)
                except ValueError as exc:
                    raise ValueError(f"subject {s.id!r}, model {label!r}: {exc}") from None
                out.append(FitTask(reduced.to_dict(), label, opts,
                                   None if timeout_s is None else float(timeout_s)))
    return out


# ---------------------------------------------------------------------- results
def model_value(doc: Mapping[str, Any] | None, si_name: str, leg: str | None) -> float | None:
    """A solved fit's output (SI, ``outputs_si``) of (si_name, leg); None when not solved."""
    if not doc or doc.get("status") != Status.SOLVED:
        return None
    v = (doc.get("outputs_si") or {}).get(si_name)
    if isinstance(v, Mapping):
        v = v.get(leg)
    return float(v) if v is not None and math.isfinite(float(v)) else None


def error_pct(pred: float | None, meas: float) -> float:
    """|relative error| in %; inf for a missing prediction (a failed fit is a miss)."""
    return math.inf if pred is None else abs(100.0 * (pred - meas) / meas)


def _other_leg(subject: Subject, name: str, leg: str | None) -> float | None:
    if leg is None or name == SPEED:
        return None
    others = [lg for lg in subject.legs if lg != leg]
    return measured_value(subject, name, others[0]) if others else None


def cv_table(docs: Mapping[tuple[str, str], Mapping[str, Any]], subjects: Sequence[Subject],
             tasks: Sequence[FitTask]) -> pd.DataFrame:
    """One row per CV task (columns :data:`CV_COLUMNS`).

    Parameters
    ----------
    docs : mapping
        ``{(subject_id, model variant): stored fit document}`` (ordinary and CV fits); a task
        without a document is a miss (status ``missing``).
    subjects : Subjects
        The cohort's subjects with ALL their data (the measured values and the baseline).
    tasks : FitTask list
        The CV tasks (:func:`cv_tasks`).
    """
    by_id = {s.id: s for s in subjects}
    rows = []
    for t in tasks:
        variant, name, leg = split_cv_variant(t.model_variant)
        s = by_id[t.subject_id]
        meas = measured_value(s, name, leg)
        si = _si_name(s, name)
        cv_doc, fit_doc = docs.get(t.key), docs.get((s.id, variant))
        pred, fitted = model_value(cv_doc, si, leg), model_value(fit_doc, si, leg)
        other = _other_leg(s, name, leg)
        rows.append({
            "variant": variant, "subject_id": s.id, "target": name, "leg": leg, "measured": meas,
            "predicted": pred, "error_pct": error_pct(pred, meas),
            "status": (cv_doc or {}).get("status", "missing"),
            "reason": None if (cv_doc or {}).get("status") == Status.SOLVED else (cv_doc or {}).get("message"),
            "fitted": fitted, "fitted_error_pct": error_pct(fitted, meas),
            "fitted_status": (fit_doc or {}).get("status", "missing"),
            OTHER_LEG: other, f"{OTHER_LEG}_error_pct": None if other is None else error_pct(other, meas),
            "cv_model": t.model_variant,
            "data_warnings": ",".join(w["code"] for w in s.warnings)})
    return pd.DataFrame(rows, columns=list(CV_COLUMNS))


def error_stats(errors: Sequence[float | None], statuses: Sequence[str] | None = None,
                threshold_pct: float = GOOD_ERROR_PCT) -> dict[str, Any]:
    """Median |error| and share strictly below ``threshold_pct`` over every attempted value (a
    miss is inf: it raises the median and is never below the threshold), n solved / attempted.
    ``None`` entries (no baseline for that value) are left out of the attempted ones."""
    e = np.array([float(x) for x in errors if x is not None], float)
    n = int(e.size)
    solved = int(np.isfinite(e).sum()) if statuses is None else sum(st == Status.SOLVED for st in statuses)
    if n == 0:
        return {"median_pct": None, "share_below_10": None, "n_solved": 0, "n_attempted": 0}
    med = float(np.median(e))
    return {"median_pct": med if math.isfinite(med) else math.inf, "share_below_10": float(np.mean(e < threshold_pct)),
            "n_solved": int(solved), "n_attempted": n}


def _thesis(law: str, subject_ids: Sequence[str]) -> dict[str, Any] | None:
    """The thesis' Err_sim numbers (six errors per subject) of ``law``: all its subjects and the
    cohort's subjects it has; None when it has no table for the law."""
    from ..subjects.datasets import THESIS_TABLES, thesis_error_tables

    if law not in THESIS_TABLES:
        return None
    tables = thesis_error_tables(law, "sim")

    def pooled(ids):
        vals = [abs(v) for sid in ids for n in SPATIOTEMPORAL_OUTPUTS
                for v in (tables[sid].get(n) or {}).values()]
        return error_stats(vals)

    same = [sid for sid in subject_ids if sid in tables]
    return {"table": THESIS_TABLES[law]["sim"], "what": "Err_sim: the six spatio-temporal errors of "
            "the thesis' fits (fitted, not predicted)", "all": pooled(list(tables)),
            "same_subjects": pooled(same) if same else None, "n_subjects_same": len(same)}


def _dof(doc: Mapping[str, Any] | None) -> dict[str, Any] | None:
    dof = (doc or {}).get("dof")
    if not isinstance(dof, Mapping):
        return None
    return {k: dof.get(k) for k in ("n_effective_unknowns", "n_data", "overdetermined", "warning")}


def _data_agree(rows: pd.DataFrame) -> pd.Series:
    """Boolean mask of the rows whose subject's data carry no contradiction warning (a table
    without the column: every row)."""
    if "data_warnings" not in rows:
        return pd.Series(True, index=rows.index)
    codes = rows["data_warnings"].astype(object).where(rows["data_warnings"].notna(), "").astype(str).str.split(",")
    return codes.map(lambda c: not set(c) & set(CONTRADICTION_WARNINGS)).astype(bool)


def cv_summary(table: pd.DataFrame, docs: Mapping[tuple[str, str], Mapping[str, Any]],
               mode: str = CV_TARGETS, baseline: str = OTHER_LEG) -> dict[str, Any]:
    """Per variant: ``predictive`` (the CV fits or predictions), ``fitted`` (the ordinary fits,
    same values), the no-model ``baseline`` (a column of ``table``: ``other_leg``, or
    ``other_trial`` for :mod:`.cv_trials`), each as :func:`error_stats`, for all held-out values
    and for the thesis' six spatio-temporal ones; ``thesis`` (Tables 4.5/4.6); ``dof`` of each
    subject's ordinary fit and the range over its CV fits."""
    from ..subjects.datasets import THESIS_HEADLINE_LAW, THESIS_TABLES

    out: dict[str, Any] = {"generated": now_iso(), "mode": mode, "threshold_pct": GOOD_ERROR_PCT,
                           "errors": "|100 (model - data) / data| (%); a CV fit not solved is a miss "
                                     "(inf: counted, never below the threshold)",
                           "baseline": baseline, "baseline_what": BASELINES[baseline],
                           "variants": {}}
    for variant, g in table.groupby("variant", sort=False):
        six = g[g.target.isin(SPATIOTEMPORAL_OUTPUTS)]
        base = g[g[baseline].notna()]

        def block(rows):
            return {"predictive": error_stats(list(rows.error_pct), list(rows.status)),
                    "fitted": error_stats(list(rows.fitted_error_pct), list(rows.fitted_status)),
                    baseline: error_stats(list(rows[f"{baseline}_error_pct"].dropna()))}

        law = variant if variant in THESIS_TABLES else THESIS_HEADLINE_LAW
        dof = {}
        for sid in dict.fromkeys(g.subject_id):
            cvs = [_dof(docs.get((sid, m))) for m in g[g.subject_id == sid].cv_model]
            cvs = [d for d in cvs if d]
            dof[sid] = {"fit": _dof(docs.get((sid, variant))),
                        "cv_n_data": sorted({d["n_data"] for d in cvs if d.get("n_data") is not None}),
                        "cv_n_effective_unknowns": sorted({d["n_effective_unknowns"] for d in cvs
                                                           if d.get("n_effective_unknowns") is not None}),
                        "cv_not_overdetermined": sum(not d.get("overdetermined", True) for d in cvs)}
        agree = _data_agree(g)
        out["variants"][variant] = {
            "all": block(g), "six": block(six),
            # the values of the subjects whose data do not contradict themselves (see
            # slipfit.models.plausibility.CONTRADICTION_WARNINGS); absent when that is all or none
            **({"data_agree": block(g[agree]),
                "data_agree_subjects": sorted(set(g.subject_id[agree]))} if 0 < agree.sum() < len(g) else {}),
            "held_out": sorted(dict.fromkeys(f"{t}.{l}" if isinstance(l, str) else t
                                             for t, l in zip(g.target, g.leg))),
            "n_subjects": int(g.subject_id.nunique()), "baseline_values": int(len(base)),
            "thesis_law": law, "thesis": _thesis(law, list(dict.fromkeys(g.subject_id))),
            "thesis_note": None if variant in THESIS_TABLES else
            f"the thesis fitted no {variant!r} model: compared with its {law} (Err_sim, fitted)",
            "dof": dof}
    return out


def _pct(v: Any) -> str:
    if v is None:
        return "-"
    return "inf" if not math.isfinite(v) else f"{v:.1f}"


def headline(summary: Mapping[str, Any], variant: str) -> str:
    """One line: ``predictive median X % (share < 10 %: Y, n/N solved) | fitted X % | other-leg
    baseline X % | thesis X %`` (``other-trial baseline`` for leave-one-trial-out)."""
    s = summary["variants"][variant]["all"]
    baseline = summary.get("baseline", OTHER_LEG)
    p, f, b = s["predictive"], s["fitted"], s[baseline]
    th = (summary["variants"][variant].get("thesis") or {}).get("all") or {}
    share = "-" if p["share_below_10"] is None else f"{p['share_below_10']:.2f}"
    return (f"{variant}: predictive median {_pct(p['median_pct'])} % (share < 10 %: {share}, "
            f"{p['n_solved']}/{p['n_attempted']} solved) | fitted {_pct(f['median_pct'])} % | "
            f"{baseline.replace('_', '-')} baseline {_pct(b['median_pct'])} % | "
            f"thesis {_pct(th.get('median_pct'))} %")


def json_safe(obj: Any) -> Any:
    """inf -> the string "inf" (JSON has no infinity); recursively."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "inf" if obj > 0 else ("-inf" if obj < 0 else None)
    if isinstance(obj, Mapping):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def predictive_errors(table: pd.DataFrame) -> dict[tuple[str, str], dict[str, Any]]:
    """``{(subject_id, variant): {output: {leg: %} or %}}``: each subject's held-out values'
    |errors| (SPEC sec. 9 ``predictive_errors_pct``; the median where several predictions of one
    value exist, e.g. from several other trials; None for a miss)."""
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for (sid, variant, name), g in table.groupby(["subject_id", "variant", "target"], sort=False):
        rec = out.setdefault((sid, variant), {})
        for leg, h in g.groupby(g.leg.fillna(""), sort=False):
            e = [float(x) for x in h.error_pct]
            v = None if not all(math.isfinite(x) for x in e) else float(np.median(e))
            if leg:
                rec.setdefault(name, {})[leg] = v
            else:
                rec[name] = v
    return out


def write_cv_files(store: CohortStore, table: pd.DataFrame, summary: Mapping[str, Any],
                   docs: Mapping[tuple[str, str], Mapping[str, Any]]) -> None:
    """Write a scheme's table and summary (:data:`CV_FILES`) and add its ``predictive_errors_pct``
    and ``cross_validation`` {mode, files} to each cross-validated subject's ordinary fit."""
    mode = summary["mode"]
    csv_name, json_name = CV_FILES[mode]
    table.to_csv(store.root / csv_name, index=False)
    write_json_atomic(store.root / json_name, json_safe(summary))
    for key, errors in predictive_errors(table).items():
        doc = docs.get(key)
        if doc is None or doc.get("status") is None:
            continue
        doc = dict(doc)
        doc["predictive_errors_pct"] = errors
        doc["cross_validation"] = {"mode": mode, "table": csv_name, "summary": json_name}
        store.write_fit(doc)


def write_cv(out: str | Path, subjects: Sequence[Subject], tasks: Sequence[FitTask],
             mode: str = CV_TARGETS) -> dict[str, Any]:
    """Write ``DIR/cv.csv`` (:func:`cv_table`) and ``DIR/cv_summary.json`` (:func:`cv_summary`)
    from the fits stored in ``out`` (and each subject's ``predictive_errors_pct``); returns the
    summary."""
    store = CohortStore(out)
    docs = {(d["subject_id"], d["model_variant"]): d for d in store.fits()}
    table = cv_table(docs, subjects, tasks)
    summary = cv_summary(table, docs, mode)
    write_cv_files(store, table, summary, docs)
    return summary


def read_cv_summaries(directory: str | Path) -> list[dict[str, Any]]:
    """Every cross-validation summary of a cohort folder (:data:`CV_FILES` order)."""
    return [s for s in (read_cv_summary(directory, m) for m in CV_MODES) if s is not None]


def read_cv_summary(directory: str | Path, mode: str = CV_TARGETS) -> dict[str, Any] | None:
    """The summary of ``mode`` (:data:`CV_FILES`) with "inf" back to inf, or None when the store
    has none."""
    import json

    p = Path(directory) / CV_FILES[mode][1]
    if not p.is_file():
        return None

    def back(o):
        if o == "inf":
            return math.inf
        if isinstance(o, dict):
            return {k: back(v) for k, v in o.items()}
        if isinstance(o, list):
            return [back(v) for v in o]
        return o

    return back(json.loads(p.read_text(encoding="utf-8")))
