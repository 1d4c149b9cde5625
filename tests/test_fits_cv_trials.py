"""Leave-one-trial-out cross-validation (issue 12, ``slipfit cohort --cv leave-one-trial-out``).

One participant walked twice, at two speeds, by the independent walker (``tests/_indep_walker.py``:
scipy only, written from SPEC 2-6): fixed pivot, velocity-based touchdown (VBLA, rho 0.3), k~ 22,
at apex speeds 0.35 and 0.30 (walking speeds ~11 % apart).  Each trial is fitted (free k~ and rho;
the apex speed an NLP variable), and each fit PREDICTS the other trial at that trial's walking
speed.  VBLA's rho does not change with speed, so the model is true across speeds: the prediction
must match the walker's other gait (1 %), where copying the other trial's values (the no-model
baseline) is off by the speed change.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pandas as pd
import pytest

from slipfit.fits.cohort.cv import read_cv_summary
from slipfit.fits.cohort.cv_trials import (OTHER_TRIAL, participant_of, trial_pairs, trial_variant,
                                           trials_table)
from slipfit.fits.cohort.run import load_subjects, run_cohort
from slipfit.fits.cohort.store import CohortStore
from slipfit.fits.report.build import build_report
from slipfit.fits.subjects.subject import Subject
from slipfit.models.status import Status

from _indep_walker import Leg, subject  # registered by conftest.py

VBLA = Leg(k=22.0, cop="fixed", touchdown="vbla", rho=0.3)
TARGETS = ("step_length", "single_support", "double_support", "stance_time")
VARIANT = {"vb": dict(model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
                      params={"k": 16.0, "rho": 0.2}, free=["k", "rho"], targets=list(TARGETS))}
TOL = 0.01


def _trial(sid: str, vx: float, y0: float, participant: str | None = "p1") -> dict:
    s, _ = subject({"R": VBLA, "L": VBLA}, "R", vx=vx, guess=(0.0, y0), sid=sid, targets=TARGETS,
                   grf=False)
    s["targets"] = {n: {lg: float(v) for lg, v in per.items()} for n, per in s["targets"].items()}
    s["model"] = {"cop": "fixed", "touchdown": "vbla", "symmetric": True}
    if participant is not None:
        s["provenance"] = {"study": {"subject": participant, "condition": f"v{vx}", "trial": "01"}}
    return s


@pytest.fixture(scope="module")
def trials():
    return [_trial("p1_slow", 0.30, 0.975), _trial("p1_fast", 0.35, 0.97)]


@pytest.fixture(scope="module")
def trial_run(trials, tmp_path_factory):
    """The cohort from a folder of subject JSON files (as ``slipfit ingest-dir`` writes them)."""
    folder = tmp_path_factory.mktemp("subjects")
    for s in trials:
        (folder / f"{s['id']}.json").write_text(json.dumps(s), encoding="utf-8")
    out = tmp_path_factory.mktemp("cvt")
    res = run_cohort(str(folder), out, ["vb"], workers=1, starts=1, identifiability=False,
                     variants=VARIANT, cv="leave-one-trial-out", progress=False)
    return res, out


def test_each_trial_predicted_from_the_other(trials, trial_run):
    res, out = trial_run
    table = pd.read_csv(out / "cv_trials.csv")
    truth = {s["id"]: s for s in trials}
    # 2 ordered pairs x 4 outputs x 2 legs
    assert len(table) == 16 and set(table.status) == {Status.SOLVED}
    assert set(zip(table.from_trial, table.subject_id)) == {("p1_slow", "p1_fast"), ("p1_fast", "p1_slow")}
    for _, r in table.iterrows():
        real = truth[r.subject_id]["targets"][r.target][r.leg]
        other = truth[r.from_trial]["targets"][r.target][r.leg]
        assert r.measured == pytest.approx(real) and r[OTHER_TRIAL] == pytest.approx(other)
        # the model is true across speeds: the other trial's fit predicts this trial's value
        assert abs(r.predicted / real - 1) < TOL, r.to_dict()
        assert r.error_pct < r[f"{OTHER_TRIAL}_error_pct"], r.to_dict()
    # the speeds differ by ~11 %: copying the other trial is off by more than the model
    s = res.cv_summary["variants"]["vb"]["all"]
    assert s["predictive"]["median_pct"] < 1.0 < s[OTHER_TRIAL]["median_pct"]
    assert s["predictive"]["n_solved"] == s["predictive"]["n_attempted"] == 16
    assert res.cv_summary["baseline"] == OTHER_TRIAL and res.cv_summary["participants"] == ["p1"]
    # each prediction walks at the predicted trial's measured speed (the RESULT's own output)
    store = CohortStore(out)
    for a, b in (("p1_slow", "p1_fast"), ("p1_fast", "p1_slow")):
        doc = store.read_fit(b, trial_variant("vb", a))
        assert doc["status"] == Status.SOLVED
        assert doc["outputs_si"]["speed"] == pytest.approx(truth[b]["speed_mps"], rel=1e-6)
        assert doc["prediction"]["walking_speed_mps"] == pytest.approx(truth[b]["speed_mps"])
    # summary.json (the ordinary fits) leaves the predictions out
    assert set(res.summary["variants"]) == {"vb"}


def test_fit_documents_carry_their_predictive_errors(trial_run):
    """SPEC sec. 9: a cross-validated FIT reports ``predictive_errors_pct``: the same errors as
    the table, on the PREDICTED trial's own fit."""
    _, out = trial_run
    table = pd.read_csv(out / "cv_trials.csv")
    store = CohortStore(out)
    for sid, g in table.groupby("subject_id"):
        doc = store.read_fit(sid, "vb")
        assert doc["cross_validation"]["mode"] == "leave-one-trial-out"
        for _, r in g.iterrows():
            assert doc["predictive_errors_pct"][r.target][r.leg] == pytest.approx(r.error_pct)


def test_rerun_reuses_fits_and_predictions(trials, trial_run):
    res, out = trial_run
    again = run_cohort([Subject.from_dict(s) for s in trials], out, ["vb"], workers=1, starts=1,
                       identifiability=False, variants=VARIANT, cv="leave-one-trial-out",
                       progress=False)
    run = CohortStore(out).read_config()["runs"][-1]
    assert run["n_predictions"] == run["n_predictions_skipped"] == 2 and not again.fitted
    assert again.cv_summary["variants"]["vb"]["all"] == res.cv_summary["variants"]["vb"]["all"]


def test_report_leads_with_both_schemes(trial_run):
    _, out = trial_run
    text = build_report(out, solution_map=False).markdown.read_text()
    first = text.split("## Quality warnings")[0]
    assert "predictive (leave-one-trial-out CV)" in first
    assert "the same participant's other trial's measured value" in first
    lead = pd.read_csv(out / "report_summary.csv")
    cv = pd.read_csv(out / "cv_trials.csv")
    pred = lead[lead.error.str.startswith("predictive (leave-one-trial-out CV), every")].iloc[0]
    assert pred.median_pct == pytest.approx(cv.error_pct.median())
    assert read_cv_summary(out) is None  # no leave-one-target-out run on this store


def _plain(sid: str, **prov) -> Subject:
    return Subject.from_dict({"id": sid, "mass_kg": 70.0, "leg_length_m": 1.0, "legs": ["R", "L"],
                              "targets": {"step_length": {"R": 0.6, "L": 0.6}},
                              **({"provenance": prov} if prov else {})})


def test_participants_and_pairs():
    subs = [_plain("a1", study={"subject": "A", "trial": "1"}), _plain("b1", participant="B"),
            _plain("a2", study={"subject": "A", "trial": "2"}), _plain("x"),
            _plain("a3", participant="ignored", study={"subject": "A"})]
    assert [participant_of(s) for s in subs] == ["A", "B", "A", None, "A"]
    pairs, alone = trial_pairs(subs)
    assert sorted((a.id, b.id) for a, b in pairs) == sorted(
        (a, b) for a in ("a1", "a2", "a3") for b in ("a1", "a2", "a3") if a != b)
    assert sorted(alone) == ["b1", "x"]


def test_unsolved_fit_of_the_other_trial_is_a_miss():
    a, b = _plain("a1", participant="A"), _plain("a2", participant="A")
    docs = {("a1", "vb"): {"status": "failed", "message": "no gait"},
            ("a2", "vb"): {"status": Status.SOLVED, "outputs_si": {"step_length": {"R": 0.6, "L": 0.6}}}}
    table = trials_table(docs, [(a, b)], ["vb"])
    assert len(table) == 2 and all(math.isinf(e) for e in table.error_pct)
    assert set(table.status) == {"missing"} and all("a1 is failed" in r for r in table.reason)
    assert list(table.fitted_error_pct) == [0.0, 0.0]


def test_folder_source_names_a_bad_file(tmp_path):
    (tmp_path / "good.json").write_text(json.dumps(_plain("g").to_dict()), encoding="utf-8")
    (tmp_path / "bad.json").write_text(json.dumps({"id": "b", "mass_kg": -3, "leg_length_m": 1.0}),
                                       encoding="utf-8")
    with pytest.raises(ValueError, match=r"bad\.json.*mass_kg"):
        load_subjects(str(tmp_path))
    (tmp_path / "bad.json").unlink()
    subs, desc = load_subjects(str(tmp_path))
    assert [s.id for s in subs] == ["g"] and desc["kind"] == "folder"


def test_cli_accepts_the_mode(tmp_path):
    """Unknown modes are refused in one line naming both schemes, before any work."""
    p = subprocess.run([sys.executable, "-m", "slipfit", "cohort", "stroke", "--cv", "leave-one-trail-out",
                        "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "leave-one-trial-out" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()
