"""Leave-one-trial-out cross-validation of a cohort (issue 12; ``slipfit cohort --cv
leave-one-trial-out``).

A participant recorded in several trials (e.g. at a comfortable and a fast speed) is one person:
each trial's ordinary fit PREDICTS every other trial of the same participant, at that trial's
measured walking speed (:func:`slipfit.fits.fitting.predict.predict`: the fitted legs and COP law
kept, the touchdown law deciding the angle), and the prediction is compared with that trial's
measured values.  The no-model baseline copies the other trial's measured values
(``other_trial``); the fitted error is the predicted trial's own ordinary fit.

- :func:`participant_of`: which participant a subject (trial) belongs to:
  ``provenance["study"]["subject"]`` (written by ``slipfit ingest-dir`` and a trials table's
  ``subject`` column) or ``provenance["participant"]``.
- :func:`trial_pairs`: the ordered (fitted, predicted) trial pairs of a cohort, and the subjects
  with no other trial (not cross-validated; the summary names them).
- :func:`predict_tasks`: one :class:`~slipfit.fits.cohort.batch.PredictTask` per pair whose fit is
  solved, stored as the predicted trial's model variant ``"<variant>/cv:trial:<fitted id>"``.
- :func:`trials_table` / :func:`write_cv_trials`: one row per (pair, output, leg) with the columns
  of :data:`slipfit.fits.cohort.cv.CV_COLUMNS` (``other_trial`` in place of ``other_leg``, plus
  ``from_trial``), ``DIR/cv_trials.csv`` and ``DIR/cv_trials_summary.json``
  (:func:`slipfit.fits.cohort.cv.cv_summary`).  A prediction that is not solved, or a fit of the
  other trial that is not, is a miss (error inf), never absent.

Units: measured and predicted values in SI (s, m); errors in %.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd

from slipfit.models.status import Status

from ..subjects.subject import Subject
from .batch import PredictTask
from .cv import (CV_COLUMNS, CV_TAG, CV_TRIALS, OTHER_LEG, OTHER_TRIAL, cv_summary, error_pct,
                 measured_value, model_value, write_cv_files)
from .store import CohortStore

#: Prefix of the held-out label of a prediction's model variant (after :data:`CV_TAG`).
TRIAL_PREFIX = "trial:"
#: The predicted trial's measured values compared, where it has them (the walking speed is
#: imposed, so not among them): per-leg timing and step length.
TRIAL_OUTPUTS = ("stance_time", "single_support", "double_support", "step_length", "step_time")
#: Columns of ``cv_trials.csv``.
TRIAL_COLUMNS = tuple(OTHER_TRIAL if c == OTHER_LEG else f"{OTHER_TRIAL}_error_pct"
                      if c == f"{OTHER_LEG}_error_pct" else c for c in CV_COLUMNS) + ("from_trial",)


def participant_of(subject: Subject) -> str | None:
    """The participant a trial belongs to (see the module docstring), or None."""
    prov = subject.provenance or {}
    study = prov.get("study") if isinstance(prov.get("study"), Mapping) else {}
    who = study.get("subject", prov.get("participant"))
    return None if who is None or str(who) == "" else str(who)


def trial_pairs(subjects: Sequence[Subject]) -> tuple[list[tuple[Subject, Subject]], list[str]]:
    """``(pairs, alone)``: every ordered (fitted, predicted) pair of two trials of one participant
    (cohort order), and the ids of the subjects with no other trial of their participant."""
    groups: dict[str, list[Subject]] = {}
    alone = []
    for s in subjects:
        who = participant_of(s)
        if who is None:
            alone.append(s.id)
        else:
            groups.setdefault(who, []).append(s)
    pairs = []
    for trials in groups.values():
        if len(trials) < 2:
            alone.append(trials[0].id)
            continue
        pairs += [(a, b) for a in trials for b in trials if a is not b]
    return pairs, alone


def trial_variant(variant: str, fitted_id: str) -> str:
    """Model variant name of the prediction of a trial from the fit of trial ``fitted_id``."""
    return f"{variant}{CV_TAG}{TRIAL_PREFIX}{fitted_id}"


def _speed(subject: Subject) -> float | None:
    v = measured_value(subject, "speed", None)
    return v if v is not None and math.isfinite(v) and v > 0 else None


def predict_tasks(pairs: Sequence[tuple[Subject, Subject]], variants: Sequence[str],
                  docs: Mapping[tuple[str, str], Mapping[str, Any]],
                  timeout_s: float | None = None) -> list[PredictTask]:
    """One prediction per (variant, pair) whose fitted trial's ordinary fit (in ``docs``) is
    solved and whose predicted trial has a walking speed.  Its ``options`` name the fit (subject,
    variant, fitted parameters and apex) and the speed, so a stored prediction is reused only for
    the same fit."""
    out = []
    for variant in variants:
        for a, b in pairs:
            doc, v = docs.get((a.id, variant)), _speed(b)
            if not doc or doc.get("status") != Status.SOLVED or v is None:
                continue
            opts = {"predict_from": {"subject_id": a.id, "model_variant": variant,
                                     "params": doc.get("params"), "apex": doc.get("apex")},
                    "walking_speed_mps": v}
            out.append(PredictTask(b.to_dict(), trial_variant(variant, a.id), opts,
                                   None if timeout_s is None else float(timeout_s),
                                   fit=dict(doc)))
    return out


def _names(subject: Subject) -> list[tuple[str, str]]:
    """(output, leg) of the subject's measured :data:`TRIAL_OUTPUTS`."""
    out = []
    for name in TRIAL_OUTPUTS:
        v = (subject.targets or {}).get(name)
        if isinstance(v, Mapping):
            out += [(name, leg) for leg in subject.legs if v.get(leg) is not None]
    return out


def trials_table(docs: Mapping[tuple[str, str], Mapping[str, Any]],
                 pairs: Sequence[tuple[Subject, Subject]], variants: Sequence[str]) -> pd.DataFrame:
    """One row per (variant, pair, measured output of the predicted trial, leg): columns
    :data:`TRIAL_COLUMNS`; ``docs`` are the store's documents (fits and predictions)."""
    rows = []
    for variant in variants:
        for a, b in pairs:
            key = (b.id, trial_variant(variant, a.id))
            pdoc, fdoc, adoc = docs.get(key), docs.get((b.id, variant)), docs.get((a.id, variant))
            if pdoc is not None:
                status, reason = pdoc.get("status"), pdoc.get("message")
            elif adoc is not None and adoc.get("status") != Status.SOLVED:
                status, reason = "missing", f"the fit of trial {a.id} is {adoc.get('status')}"
            elif _speed(b) is None:
                status, reason = "missing", f"trial {b.id} has no walking speed"
            else:
                status, reason = "missing", "not predicted"
            for name, leg in _names(b):
                meas = measured_value(b, name, leg)
                pred, fitted = model_value(pdoc, name, leg), model_value(fdoc, name, leg)
                other = measured_value(a, name, leg)
                rows.append({
                    "variant": variant, "subject_id": b.id, "target": name, "leg": leg,
                    "measured": meas, "predicted": pred, "error_pct": error_pct(pred, meas),
                    "status": status, "reason": None if status == Status.SOLVED else reason,
                    "fitted": fitted, "fitted_error_pct": error_pct(fitted, meas),
                    "fitted_status": (fdoc or {}).get("status", "missing"),
                    OTHER_TRIAL: other,
                    f"{OTHER_TRIAL}_error_pct": None if other is None else error_pct(other, meas),
                    "cv_model": key[1], "from_trial": a.id})
    return pd.DataFrame(rows, columns=list(TRIAL_COLUMNS))


def write_cv_trials(out: str | Path, subjects: Sequence[Subject], variants: Sequence[str]) -> dict[str, Any]:
    """Write ``DIR/cv_trials.csv`` (:func:`trials_table`) and ``DIR/cv_trials_summary.json``
    (:func:`slipfit.fits.cohort.cv.cv_summary` with the ``other_trial`` baseline, plus the
    participants, the pairs and the trials without another) from the documents stored in
    ``out``, and each predicted trial's ``predictive_errors_pct``; returns the summary."""
    store = CohortStore(out)
    docs = {(d["subject_id"], d["model_variant"]): d for d in store.fits()}
    pairs, alone = trial_pairs(subjects)
    table = trials_table(docs, pairs, variants)
    summary = cv_summary(table, docs, CV_TRIALS, baseline=OTHER_TRIAL)
    summary["participants"] = sorted({participant_of(a) for a, _ in pairs})
    summary["pairs"] = [{"fitted": a.id, "predicted": b.id, "participant": participant_of(a)}
                        for a, b in pairs]
    summary["not_cross_validated"] = {"subjects": alone, "why": "no other trial of the same "
                                      "participant (provenance.study.subject or provenance.participant)"}
    write_cv_files(store, table, summary, docs)
    return summary
