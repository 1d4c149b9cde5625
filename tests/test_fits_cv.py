"""Leave-one-target-out cross-validation of a cohort (issue 12, ``slipfit cohort --cv``).

The cohorts come from the independent walker (``tests/_indep_walker.py``: scipy only, written from
SPEC 2-6): fixed pivot, angle touchdown, symmetric; data step length, single and double support
per leg and the WALKING speed; the fit frees k~ and the apex speed (the touchdown angle is given).
Noise-free and over-determined without any one value, the model is true, so each held-out value
is PREDICTED exactly by the fit to the rest; a corrupted datum is predicted at its true value
(cross-validation exposes the outlier the ordinary fit absorbs).
"""
from __future__ import annotations

import math
import subprocess
import sys

import pandas as pd
import pytest

from slipfit.fits.cohort.batch import run_one
from slipfit.fits.cohort.cv import (OTHER_LEG, cv_summary, cv_table, cv_tasks, headline,
                                    held_out_keys, split_cv_variant, without_datum)
from slipfit.fits.cohort.run import run_cohort
from slipfit.fits.cohort.store import CohortStore, doc_input_warnings
from slipfit.fits.report.build import build_report
from slipfit.fits.subjects.datasets import stroke_cohort
from slipfit.fits.subjects.subject import Subject
from slipfit.models.status import Status

from _indep_walker import Leg, subject  # registered by conftest.py

TARGETS = ("step_length", "single_support", "double_support")
#: A fast variant: fixed pivot, symmetric, k~ and the apex speed free; the touchdown angle given.
VARIANT = {"fp": dict(model={"cop": "fixed", "symmetric": True}, free=["k", "apex_speed"],
                      targets=list(TARGETS))}
TRUTH = (("a", 18.0, 0.33), ("b", 22.0, 0.35))
CORRUPT = 1.25  # the corrupted step length: 25 % above the walker's


def _subject(sid: str, k: float, td: float) -> dict:
    leg = Leg(k=k, td_angle=td, cop="fixed")
    s, _ = subject({"R": leg, "L": leg}, "R", vx=0.35, guess=(0.0, 0.97), sid=sid, targets=TARGETS,
                   grf=False)
    s["targets"] = {n: {lg: float(v) for lg, v in per.items()} for n, per in s["targets"].items()}
    s.update(model={"cop": "fixed", "symmetric": True}, params={"k": 20.0, "td_angle": td})
    return s


@pytest.fixture(scope="module")
def walkers():
    """The walkers' true subjects and a cohort with subject b's step_length.R corrupted."""
    true = [_subject(*t) for t in TRUTH]
    bad = [dict(s) for s in true]
    bad[1] = {**true[1], "targets": {**true[1]["targets"],
                                     "step_length": {**true[1]["targets"]["step_length"]}}}
    bad[1]["targets"]["step_length"]["R"] *= CORRUPT
    return true, bad


@pytest.fixture(scope="module")
def cv_run(walkers, tmp_path_factory):
    _, bad = walkers
    out = tmp_path_factory.mktemp("cv")
    res = run_cohort(bad, out, ["fp"], workers=1, starts=1, identifiability=False, variants=VARIANT,
                     cv="leave-one-target-out", progress=False)
    return res, out


def test_cv_predicts_the_true_values_and_exposes_the_corrupted_one(walkers, cv_run):
    true, _ = walkers
    res, out = cv_run
    table = pd.read_csv(out / "cv.csv")
    # every value of each fit's target set held out once: 3 targets x 2 legs + the walking speed
    assert len(table) == 2 * 7 and set(table.status) == {Status.SOLVED}
    truth = {s["id"]: s for s in true}
    for _, r in table.iterrows():
        t = truth[r.subject_id]
        real = t["speed_mps"] if r.target == "speed" else t["targets"][r.target][r.leg]
        if (r.subject_id, r.target, r.leg) == ("b", "step_length", "R"):
            # the model (fitted to the rest) predicts the walker's step, not the corrupted datum
            assert abs(r.predicted / real - 1) < 0.01, r.to_dict()
            assert r.error_pct > 15.0 and abs(r.measured / real - CORRUPT) < 1e-9
            # the ordinary fit absorbs part of the outlier: its fitted value sits between the two
            assert real < r.fitted < r.measured
        elif r.subject_id == "a":
            # the model is true and the data noise-free: each held-out value predicted within 1 %
            assert abs(r.predicted / real - 1) < 0.01, r.to_dict()
            assert r.error_pct < 1.0
    s = res.cv_summary["variants"]["fp"]
    assert s["all"]["predictive"]["n_solved"] == s["all"]["predictive"]["n_attempted"] == 14
    # SPEC sec. 9: each cross-validated FIT carries its held-out values' errors (as in cv.csv)
    store = CohortStore(out)
    for sid, g in table.groupby("subject_id"):
        doc = store.read_fit(sid, "fp")
        assert doc["cross_validation"]["mode"] == "leave-one-target-out"
        for _, r in g.iterrows():
            v = doc["predictive_errors_pct"][r.target]
            assert (v if r.target == "speed" else v[r.leg]) == pytest.approx(r.error_pct)
    # summary.json (the ordinary fits' summary) leaves the CV fits out
    assert set(res.summary["variants"]) == {"fp"}


def test_held_out_datum_is_absent(walkers):
    """The CV task of a value does not depend on that value: changing it changes neither the
    task (subject data, options) nor the fitted parameters."""
    true, _ = walkers
    s1 = Subject.from_dict(true[0])
    d2 = {**true[0], "targets": {**true[0]["targets"], "single_support": {
        **true[0]["targets"]["single_support"], "L": true[0]["targets"]["single_support"]["L"] * 1.4}}}
    s2 = Subject.from_dict(d2)
    t1 = {t.model_variant: t for t in cv_tasks([s1], ["fp"], starts=1, variants=VARIANT)}
    t2 = {t.model_variant: t for t in cv_tasks([s2], ["fp"], starts=1, variants=VARIANT)}
    key = "fp/cv:single_support.L"
    assert t1[key].subject == t2[key].subject and t1[key].options == t2[key].options
    assert "L" not in t1[key].subject["targets"]["single_support"]
    # every other CV task sees the changed value, so it differs
    assert t1["fp/cv:step_length.R"].subject != t2["fp/cv:step_length.R"].subject
    p1, p2 = (run_one(t[key])["params"] for t in (t1, t2))
    assert p1 == p2
    # the walking speed held out: no speed_mps, so neither a target nor an equality
    sp = t1["fp/cv:speed"].subject
    assert "speed_mps" not in sp and "speed" not in sp["targets"]


def test_held_out_touchdown_angle_leaves_no_trace():
    """Stroke subject: the measured theta_td of one leg goes from the targets AND from the start
    values (params), the other leg's stays; the walking speed held out is gone altogether."""
    s = stroke_cohort()[0]
    from slipfit.fits.cohort.variants import subject_options

    keys = held_out_keys(s, subject_options(s, "omega2", starts=1))
    assert ("theta_td", "MP") in keys and ("speed", None) in keys and len(keys) == 9
    r = without_datum(s, "theta_td", "MP")
    assert "MP" not in r.targets["theta_td"] and r.targets["theta_td"]["LP"] == s.targets["theta_td"]["LP"]
    assert r.params["td_angle"]["MP"] != s.targets["theta_td"]["MP"]
    assert r.params["td_angle"]["LP"] == s.params["td_angle"]["LP"]
    assert without_datum(s, "speed", None).speed_mps is None


def test_failures_count_as_misses_and_other_leg_baseline(walkers):
    """A CV fit not solved is a miss (error inf, never below 10 %), never absent; the other-leg
    baseline is the other leg's measured value."""
    _, bad = walkers
    subj = [Subject.from_dict(s) for s in bad]
    tasks = cv_tasks(subj, ["fp"], starts=1, variants=VARIANT)
    docs = {}
    for t in tasks:
        _, name, leg = split_cv_variant(t.model_variant)
        src = next(s for s in subj if s.id == t.subject_id)
        meas = src.speed_mps if name == "speed" else src.targets[name][leg]
        # a stand-in "fit" that predicts every value 5 % high, except one failed fit per subject
        failed = name == "double_support" and leg == "L"
        out = {"speed": meas * 1.05} if name == "speed" else {name: {leg: meas * 1.05}}
        docs[t.key] = {"status": "failed" if failed else Status.SOLVED, "message": "x",
                       "outputs_si": {} if failed else out}
    table = cv_table(docs, subj, tasks)
    assert len(table) == len(tasks) == 14
    miss = table[table.status == "failed"]
    assert len(miss) == 2 and all(math.isinf(e) for e in miss.error_pct)
    summ = cv_summary(table, docs)["variants"]["fp"]["all"]
    p = summ["predictive"]
    assert p["n_attempted"] == 14 and p["n_solved"] == 12
    assert p["share_below_10"] == pytest.approx(12 / 14)  # the misses count, as not < 10 %
    assert p["median_pct"] == pytest.approx(5.0)
    # baseline by hand: the other leg's measured value, per-leg values only
    by_hand = []
    for s in subj:
        for n in TARGETS:
            for leg, other in (("R", "L"), ("L", "R")):
                by_hand.append(abs(100 * (s.targets[n][other] - s.targets[n][leg]) / s.targets[n][leg]))
    b = summ[OTHER_LEG]
    assert b["n_attempted"] == 12
    assert b["median_pct"] == pytest.approx(float(pd.Series(by_hand).median()))
    assert b["share_below_10"] == pytest.approx(sum(e < 10 for e in by_hand) / 12)
    row = table[(table.subject_id == "b") & (table.target == "step_length") & (table.leg == "L")].iloc[0]
    assert row[OTHER_LEG] == pytest.approx(bad[1]["targets"]["step_length"]["R"])
    assert "predictive median 5.0 %" in headline(cv_summary(table, docs), "fp")


def test_subjects_whose_data_contradict_themselves_are_summarised_apart(walkers):
    """A subject whose walking speed its own stride contradicts (speed = stride length / stride
    time, SPEC sec. 6) carries the input warning into its CV rows, and the summary also gives
    the predictive error and the baseline over the other subjects alone."""
    true, _ = walkers
    off = {**true[1], "speed_mps": true[1]["speed_mps"] * 1.5}
    subj = [Subject.from_dict(s) for s in (true[0], off)]
    assert [w["code"] for w in subj[0].warnings] == []
    assert [w["code"] for w in subj[1].warnings] == ["stride_speed_unusual"]
    tasks = cv_tasks(subj, ["fp"], starts=1, variants=VARIANT)
    docs = {}
    for t in tasks:  # stand-in predictions: 5 % high for a, 30 % for b
        _, name, leg = split_cv_variant(t.model_variant)
        src = next(s for s in subj if s.id == t.subject_id)
        meas = src.speed_mps if name == "speed" else src.targets[name][leg]
        f = 1.05 if t.subject_id == "a" else 1.30
        docs[t.key] = {"status": Status.SOLVED, "message": "x",
                       "outputs_si": {"speed": meas * f} if name == "speed" else {name: {leg: meas * f}}}
    table = cv_table(docs, subj, tasks)
    assert set(table[table.subject_id == "b"].data_warnings) == {"stride_speed_unusual"}
    v = cv_summary(table, docs)["variants"]["fp"]
    assert v["data_agree_subjects"] == ["a"]
    assert v["data_agree"]["predictive"]["median_pct"] == pytest.approx(5.0)
    assert v["data_agree"]["predictive"]["n_attempted"] == (table.subject_id == "a").sum()
    assert v["all"]["predictive"]["median_pct"] > 5.0
    # no contradiction anywhere: no such subset
    plain = cv_summary(table.assign(data_warnings=""), docs)["variants"]["fp"]
    assert "data_agree" not in plain


def test_input_warnings_reach_the_table_summary_and_report(walkers, tmp_path):
    """A subject whose speed contradicts its stride is fitted as given, and its input warning is
    in the results table, the cohort summary and the report; the other subject has none."""
    true, _ = walkers
    off = {**true[1], "speed_mps": true[1]["speed_mps"] * 1.5}
    run_cohort([true[0], off], tmp_path, ["fp"], workers=1, starts=1, identifiability=False,
               variants=VARIANT, progress=False)
    rows = pd.read_csv(tmp_path / "results.csv").set_index("subject_id")
    assert rows.loc["b", "input_warnings"] == "stride_speed_unusual"
    assert pd.isna(rows.loc["a", "input_warnings"]) or rows.loc["a", "input_warnings"] == ""
    stored = CohortStore(tmp_path).fits()
    assert next(d for d in stored if d["subject_id"] == "b")["subject"]["speed_mps"] == off["speed_mps"]
    summary = (tmp_path / "summary.md").read_text()
    assert "input warnings (1 of 2 subjects" in summary and "- b: [stride_speed_unusual]" in summary
    report = build_report(tmp_path, solution_map=False).markdown.read_text()
    section = report.split("## Input warnings")[1].split("\n## ")[0]
    assert "b / fp: [stride_speed_unusual]" in section and "a / fp" not in section
    # a timeout's document holds only the subject: its warnings are judged from it
    assert [w["code"] for w in doc_input_warnings({"status": "timeout", "subject": off})] == \
        ["stride_speed_unusual"]
    assert doc_input_warnings({"status": "timeout", "subject": true[0]}) == []


def test_report_leads_with_cv_table(cv_run, tmp_path):
    _, out = cv_run
    rep = build_report(out, solution_map=False)
    text = rep.markdown.read_text()
    first = text.split("## Quality warnings")[0]
    assert "predictive (leave-one-target-out CV)" in first and "no-model baseline" in first
    assert "Table 4.6" in first and "independent data" in first
    assert {f.model for f in rep.fits} == {"fp"}  # CV fits summarised, not drawn one by one
    lead = pd.read_csv(out / "report_summary.csv")
    cv = pd.read_csv(out / "cv.csv")
    pred = lead[lead.error.str.startswith("predictive (leave")].iloc[0]
    assert pred.median_pct == pytest.approx(cv.error_pct.median())


def test_report_without_cv_says_so(walkers, tmp_path):
    true, _ = walkers
    run_cohort(true[:1], tmp_path, ["fp"], workers=1, starts=1, identifiability=False,
               variants=VARIANT, progress=False)
    text = build_report(tmp_path, solution_map=False).markdown.read_text()
    assert "No cross-validation was run" in text.split("## Quality warnings")[0]


def test_cli_bad_cv_value_exits_2_with_one_line(tmp_path):
    p = subprocess.run([sys.executable, "-m", "slipfit", "cohort", "stroke", "--models", "omega2",
                        "--cv", "leave-one-out", "--out", str(tmp_path / "x")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "leave-one-out" in lines[0] and "leave-one-target-out" in lines[0]
    assert not (tmp_path / "x").exists()  # refused before any work
