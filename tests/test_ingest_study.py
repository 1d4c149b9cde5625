"""Lab folders (``slipfit ingest-dir``): trials found by a name pattern, one subject per trial, a
tidy table that ``slipfit cohort`` takes, per-condition mean +- SD subjects whose spread weighs
the fit, and bad trials listed with their reason while the rest go on."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import _lab_facts as lf  # registered by conftest.py
from slipfit.fits.fitting.objective import SPREAD_FACTOR_BOUNDS, FitObjective
from slipfit.fits.ingest.study import combine_trials, find_trials, ingest_dir, read_meta
from slipfit.fits.subjects.subject import Subject


@pytest.fixture
def lab(shared_dir):
    d = shared_dir / "data" / "real" / "schreiber_moissenet2019_dev"
    if not d.is_dir():
        pytest.skip(f"lab data not found: {d}")
    return d


def _cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slipfit", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def test_find_trials_builtin_pattern_and_companions(lab, tmp_path):
    trials = find_trials(lab)
    assert [t.id for t in trials] == sorted(n for n, *_ in lf.schreiber_trials(lab))
    for t in trials:
        assert [f.suffix for f in t.files] == [".mot", ".xml", ".trc"]
        assert t.files[0].name == f"{t.id}_grf.mot"
    c3d = find_trials(lab, prefer="c3d")
    assert all([f.suffix for f in t.files] == [".c3d", ".trc"] for t in c3d)
    # the original layout SUBJECT/dynamic/SUBJECT_C4_05_grf.mot matches the built-in pattern too
    (tmp_path / "2014001" / "dynamic").mkdir(parents=True)
    src = lab / "2014001"
    for f in src.glob("2014001_C4_05*"):
        shutil.copy(f, tmp_path / "2014001" / "dynamic" / f.name)
    (t,) = find_trials(tmp_path)
    assert (t.subject, t.condition, t.trial) == ("2014001", "C4", "05")
    # a user pattern: the groups come from the folder and the name
    (tmp_path / "S9" / "fast").mkdir(parents=True)
    for f in src.glob("2014001_C5_01*"):
        shutil.copy(f, tmp_path / "S9" / "fast" / f.name.replace("2014001_C5_01", "walk3"))
    got = find_trials(tmp_path, r"^(?P<subject>S\d+)/(?P<condition>[a-z]+)/walk(?P<trial>\d+)_grf\.mot$")
    assert [(t.subject, t.condition, t.trial) for t in got] == [("S9", "fast", "3")]
    with pytest.raises(ValueError, match=r"lacks the named group\(s\) \['trial'\]"):
        find_trials(tmp_path, r"(?P<subject>x)(?P<condition>y)")


def test_read_meta_columns(lab, tmp_path):
    meta = read_meta(lab / "anthropometrics.csv")
    assert meta["2014004"]["mass_kg"] == 72.5 and meta["2014004"]["height_m"] == 1.77
    assert "leg_length_m" not in meta["2014004"]  # the dataset's segment lengths are not l0
    assert meta["2014004"]["extra"]["rightLegLength"] == "0.829"
    bad = tmp_path / "m.csv"
    bad.write_text("subject,mass\nA,70\nB,heavy\n")
    with pytest.raises(ValueError, match=r"m\.csv: row 3 \(subject 'B'\), column 'mass': 'heavy'"):
        read_meta(bad)


def test_ingest_dir_then_cohort_end_to_end(lab, tmp_path):
    """``slipfit ingest-dir`` on the shared folder, then ``slipfit cohort`` on its table (1 start,
    omega2) and ``slipfit report``: one fit per trial, a tidy results table, the report."""
    study = tmp_path / "study"
    r = _cli("ingest-dir", lab, "--subjects", lab / "anthropometrics.csv", "--out", study,
             "--workers", 1, "--no-progress")
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(study / "trials.csv", dtype={"id": str, "subject": str, "trial": str})
    names = [n for n, *_ in lf.schreiber_trials(lab)]
    assert sorted(table["id"]) == names and len(table) == 6
    assert (study / "bad_trials.csv").read_text().strip().count("\n") == 0  # header only
    mass = lf.masses(lab)
    for _, row in table.iterrows():
        name = row["id"]
        _, mot, xml, trc, _ = next(t for t in lf.schreiber_trials(lab) if t[0] == name)
        f = lf.trial_facts(mot, xml, trc, mass[row["subject"]])
        # the tidy row is the trial's subject: its targets against the independent facts
        assert row["condition"] in ("C4", "C5") and row["mass_kg"] == mass[row["subject"]]
        for foot in ("R", "L"):
            assert row[f"target.stance_time.{foot}"] == pytest.approx(f.stance[foot], rel=0.02)
        assert row[f"target.double_support.{f.leading}"] == pytest.approx(f.double_support, rel=0.02)
        assert row[f"source.double_support.{f.leading}"] == "plates"
        assert row["target.speed"] == pytest.approx(f.speed, rel=0.02)
        s = Subject.from_row(row)
        js = Subject.from_json(study / "subjects" / f"{name}.json")
        assert s.targets == js.targets and s.provenance["study"]["condition"] == row["condition"]
    # per condition: one trial each here, so no spread across trials
    cond = pd.read_csv(study / "conditions.csv", dtype={"id": str})
    assert sorted(cond["id"]) == sorted({n.rsplit("_", 1)[0] for n in names})
    out = tmp_path / "cohort"
    r = _cli("cohort", study / "trials.csv", "--models", "omega2", "--starts", 1, "--workers", 1,
             "--out", out, "--no-progress")
    assert r.returncode == 0, r.stdout + r.stderr
    res = pd.read_csv(out / "results.csv", dtype={"subject_id": str})
    assert sorted(res["subject_id"]) == names and (res["status"] == "solved").all()
    for name in names:
        fit = json.loads((out / "fits" / f"{name}__omega2.json").read_text())
        assert fit["status"] == "solved" and fit["periodicity_residual"] < 1e-6
        # the fit used what the trial has: one double support, both step lengths
        assert set(fit["errors_pct"]["double_support"]) == {next(
            k.split(".")[-1] for k in table.columns if k.startswith("target.double_support.")
            and not pd.isna(table.set_index("id").loc[name, k]))}
    r = _cli("report", out, "--no-map")
    assert r.returncode == 0, r.stderr
    report = (out / "report.md").read_text()
    assert all(n in report for n in names)


@pytest.mark.parametrize("workers", [1, 2])
def test_bad_trials_listed_rest_go_on(lab, tmp_path, workers):
    """A trial whose plate is dead and a subject missing from META are listed with their reason;
    the good trial is ingested: the same in this process and on the package's process pool."""
    root = tmp_path / "lab"
    for sid in ("2014001", "2014004"):
        (root / sid).mkdir(parents=True)
    for f in (lab / "2014001").glob("2014001_C4_05*"):
        shutil.copy(f, root / "2014001" / f.name)
    for f in (lab / "2014001").glob("2014001_C5_01*"):
        shutil.copy(f, root / "2014001" / f.name)
    for f in (lab / "2014004").glob("2014004_C4_02*"):
        shutil.copy(f, root / "2014004" / f.name)
    # kill plate 1 of 2014001_C5_01 (its L foot)
    mot = root / "2014001" / "2014001_C5_01_grf.mot"
    lines = mot.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.strip() == "endheader")
    names = lines[k + 1].split()
    cols = [names.index(f"ground_force_1_{c}") for c in ("vx", "vy", "vz", "px", "py", "pz")]
    rows = []
    for ln in lines[k + 2:]:
        v = ln.split()
        for j in cols:
            v[j] = "0"
        rows.append("\t".join(v))
    mot.write_text("\n".join(lines[:k + 2] + rows) + "\n")
    meta = tmp_path / "meta.csv"
    meta.write_text("subjectID,mass,height\n2014001,67,1.66\n")
    res = ingest_dir(root, meta, tmp_path / "out", workers=workers, progress=False)
    assert list(res.table["id"]) == ["2014001_C4_05"]
    bad = res.bad.set_index("trial")
    assert set(bad.index) == {"01", "02"}
    assert "2014001_C5_01_grf.mot: foot L: never on a plate" in bad.loc["01", "reason"]
    assert "subject '2014004' has no row in" in bad.loc["02", "reason"]
    assert (tmp_path / "out" / "bad_trials.csv").exists()


def test_condition_spread_weighs_the_fit(lab, tmp_path):
    """Two trials of one condition: the combined subject's targets are the trial means, its
    spread their SD (ddof 1), and the fit objective weighs each target by (cv_ref / cv)^2
    (cv = SD / mean, cv_ref the median cv), computed here by hand."""
    root = tmp_path / "lab" / "2014001"
    root.mkdir(parents=True)
    for src, dst in (("2014001_C4_05", "2014001_C4_05"), ("2014001_C5_01", "2014001_C4_06")):
        for f in (lab / "2014001").glob(f"{src}*"):
            shutil.copy(f, root / f.name.replace(src, dst))
    res = ingest_dir(tmp_path / "lab", lab / "anthropometrics.csv", tmp_path / "out", workers=1,
                     progress=False)
    assert len(res.table) == 2 and len(res.conditions) == 1
    a, b = res.subjects["2014001_C4_05"], res.subjects["2014001_C4_06"]
    comb = json.loads((tmp_path / "out" / "conditions" / "2014001_C4.json").read_text())
    s = Subject.from_dict(comb)
    for leg in ("R", "L"):
        vals = [a["targets"]["stance_time"][leg], b["targets"]["stance_time"][leg]]
        assert s.targets["stance_time"][leg] == pytest.approx(np.mean(vals), rel=1e-12)
        assert s.spread["stance_time"][leg] == pytest.approx(np.std(vals, ddof=1), rel=1e-12)
    # the two trials lead with different feet: each foot's double support from one trial only
    assert set(s.targets["double_support"]) == {"R", "L"} and "double_support" not in s.spread
    # the same from the conditions table (cohort input): spread columns round trip
    row = res.conditions.iloc[0]
    assert Subject.from_row(row).spread == s.spread
    # fit weights: (cv_ref / cv)^2 over the spatio-temporal targets with a spread
    names = ["stance_time", "step_length", "single_support"]
    obj = FitObjective.from_subject(s, targets=names)
    # ... over every target the objective holds (the walking speed joins the named ones: it is
    # data whenever the subject carries it, issue 12)
    def _sd_val(n, l):
        sd, val = s.spread.get(n), s.targets.get(n)
        return (sd.get(l), val.get(l)) if isinstance(sd, dict) else (sd, val)
    cv = {(n, l): _sd_val(n, l)[0] / abs(_sd_val(n, l)[1]) for n, l in obj.target_keys
          if n in s.spread and (_sd_val(n, l)[0] or 0) > 0}
    assert {n for n, _ in cv} >= set(names)
    ref = np.median(list(cv.values()))
    lo, hi = SPREAD_FACTOR_BOUNDS
    for (n, l), w in zip(obj.target_keys, obj.target_weights):
        want = np.clip((ref / cv[(n, l)]) ** 2, lo, hi) if (n, l) in cv else 1.0
        assert w == pytest.approx(want, rel=1e-12)
    assert len(set(np.round(obj.target_weights, 9))) > 1  # the spread made them differ
    # a weight the caller names is the caller's
    obj2 = FitObjective.from_subject(s, weights={"stance_time": 2.0}, targets=names)
    for (n, _), w in zip(obj2.target_keys, obj2.target_weights):
        if n == "stance_time":
            assert w == 2.0
    assert combine_trials([a], "one")["spread"] == {}
