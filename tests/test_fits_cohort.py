"""Cohort batches: store format, rerun after a kill, failures and timeouts, worker-count and dask
independence, bad input, thesis comparison tables."""
from __future__ import annotations

import importlib
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from _cohort_subjects import KFIT, geyer_subject

from slipfit.fits.cohort import batch as B
from slipfit.fits import cohort as C
from slipfit.fits.subjects.datasets import stroke_cohort
from slipfit.fits.fitting.options import resolve_config
from slipfit.fits.cohort.store import CohortStore, read_json_strict, write_json_atomic
from slipfit.fits.subjects.subject import Subject

#: Two stroke subjects that the omega2 fit handles in seconds (one start each).
STROKE_IDS = ["stroke_01", "stroke_07"]
STROKE_OPTS = dict(starts=1, timeout_s=300.0, progress=False)



def falling_subject(sid: str = "falls") -> dict:
    """k~ = 1, 0.6 rad and apex speed 0.05: no start walks (every start fails)."""
    return {"id": sid, "mass_kg": 70.0, "leg_length_m": 1.0, "legs": ["R", "L"],
            "speed_mps": 0.05 * math.sqrt(9.81),
            "targets": {"step_length": {"R": 0.6, "L": 0.6}, "single_support": {"R": 0.4, "L": 0.4}},
            "model": {"cop": "fixed", "symmetric": True}, "params": {"k": 1.0, "td_angle": 0.6}}


def _table(path: Path) -> pd.DataFrame:
    return CohortStore(path).read_results().drop(columns=["wall_s"])


@pytest.fixture(scope="module")
def stroke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("stroke_w1")
    run = C.run_cohort("stroke", out, "omega2", subject_ids=STROKE_IDS, workers=1, **STROKE_OPTS)
    return out, run


# ---------------------------------------------------------------------- (a) store format
def test_batch_writes_one_json_per_fit_and_a_matching_table(stroke_run):
    out, run = stroke_run
    store = CohortStore(out)
    files = sorted(p.name for p in (out / "fits").glob("*.json"))
    assert files == [f"{sid}__omega2.json" for sid in STROKE_IDS]
    table = store.read_results()
    assert list(table.subject_id) == STROKE_IDS and set(table.model) == {"omega2"}
    assert (table.status == "solved").any(), "no stroke fit solved: nothing below is checked"
    subjects = {s.id: s for s in stroke_cohort()}
    for _, row in table.iterrows():
        doc = read_json_strict(store.fit_path(row.subject_id, "omega2"))   # strict JSON
        assert doc["model_variant"] == "omega2" and doc["subject_id"] == row.subject_id
        assert Subject.from_dict(doc["subject"]).to_dict() == subjects[row.subject_id].to_dict()
        assert row.status == doc["status"] and row.reason == doc["message"]
        opts = doc["fit_options"]
        assert opts["free"] == ["k.MP", "k.LP", "mu.MP", "mu.LP", "td_angle.MP", "td_angle.LP", "apex_speed"]
        assert opts["apex_speed_mps"] == subjects[row.subject_id].provenance["apex_speed_mps_table_4_1"]
        assert opts["targets"] == ["step_length", "single_support", "double_support", "theta_td"]  # + measured angles (issue 12)
        if doc["status"] == "solved":
            assert row.fit_objective == pytest.approx(doc["fit_objective"], rel=1e-12)
            for leg in ("MP", "LP"):
                assert row[f"param.k.{leg}"] == pytest.approx(doc["params"]["k"][leg], rel=1e-12)
                assert row[f"param_si.k.{leg}"] == pytest.approx(doc["params_si"]["k"][leg], rel=1e-12)
                for name in ("step_length", "single_support", "double_support"):
                    assert row[f"err.{name}.{leg}"] == pytest.approx(doc["errors_pct"][name][leg], rel=1e-12)
            assert row["sym.step_length.ratio"] == pytest.approx(doc["symmetry"]["step_length"]["ratio"])
            assert row.speed_model_mps == pytest.approx(doc["outputs_si"]["speed"])
        else:
            assert isinstance(row.reason, str) and row.reason
    cfg = read_json_strict(out / "config.json")
    assert cfg["slipfit_version"] and cfg["source"]["name"] == "stroke"
    assert cfg["variants"]["omega2"] == json.loads(json.dumps(C.VARIANTS["omega2"]))
    assert [r["n_fitted"] for r in cfg["runs"]] == [2] and cfg["runs"][0]["finished"]
    assert sorted((e["subject_id"], e["model"]) for e in store.read_log()) == [(s, "omega2") for s in STROKE_IDS]


# ---------------------------------------------------------------------- (e) worker count
def test_worker_count_does_not_change_the_table(stroke_run, tmp_path):
    out, _ = stroke_run
    C.run_cohort("stroke", tmp_path, "omega2", subject_ids=STROKE_IDS, workers=2, **STROKE_OPTS)
    pd.testing.assert_frame_equal(_table(out), _table(tmp_path))


# ---------------------------------------------------------------------- (f) dask
def test_dask_local_cluster_gives_the_same_table(stroke_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    out, _ = stroke_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        run = C.run_cohort("stroke", tmp_path, "omega2", subject_ids=STROKE_IDS,
                           scheduler=cluster.scheduler_address, **STROKE_OPTS)
    assert len(run.fitted) == 2
    pd.testing.assert_frame_equal(_table(out), _table(tmp_path))


# ---------------------------------------------------------------------- summary
def test_summary_sets_our_errors_beside_the_thesis(stroke_run):
    out, run = stroke_run
    summary = C.write_summary(out)
    assert read_json_strict(out / "summary.json")["variants"].keys() == {"omega2"}
    s = summary["variants"]["omega2"]
    assert [p["subject_id"] for p in s["per_subject"]] == STROKE_IDS
    # the thesis' own baseline (fits/subjects/data/README.md): Table 4.6 median 32.2 %, share 0.20
    assert s["errors"]["thesis_sim_all"]["median_pct"] == pytest.approx(32.2, abs=0.05)
    assert s["errors"]["thesis_sim_all"]["share_below_10"] == pytest.approx(0.20, abs=0.005)
    for p in s["per_subject"]:
        assert len(p["thesis_sim_pct"]) == 6 and len(p["thesis_cum_pct"]) == 6
        assert set(p["thesis_symmetry"]["sim"]) == {"step_length", "step_time"}
        if p["status"] == "solved":
            assert len(p["errors_pct"]) == 6
            assert p["k"]["ratio"] == pytest.approx(p["k"]["MP"] / p["k"]["LP"])
    # ours, rebuilt from the stored fits' own Err_sim (not from the summary)
    docs = [read_json_strict(f) for f in sorted((out / "fits").glob("*.json"))]
    vals = sorted(v for d in docs if d["status"] == "solved" for v in d["err_sim"]["errors"])
    assert vals, "no stroke fit solved"
    assert s["errors"]["ours"]["n_errors"] == len(vals) == 6 * sum(d["status"] == "solved" for d in docs)
    assert s["errors"]["ours"]["share_below_10"] == pytest.approx(sum(v < 10 for v in vals) / len(vals))
    md = (out / "summary.md").read_text()
    assert "## omega2" in md and all(sid in md for sid in STROKE_IDS) and "Table 4.6" in md


def test_symmetry_table_4_7_maps_rows_to_subjects():
    t = C.thesis_symmetry_table()
    assert len(t) == 18
    mapped = t.dropna(subset=["subject"])
    assert sorted(mapped.subject.astype(int)) == list(range(1, 16))
    assert t.subject.isna().sum() == 3                                  # Sharbafi's rows
    row12 = t[t.subject == 12].iloc[0]                                  # 0.16 m/s (Table 4.1)
    assert row12.speed_mps == 0.16 and row12.omega2_sim_sl == -2.48 and row12.omega2_sim_st == 2.05


# ---------------------------------------------------------------------- (c) failures, (d) timeout
def test_falling_subject_is_recorded_as_failed_and_the_others_finish(tmp_path):
    """The apex speed FIXED by the variant at the Geyer walker's 1.097 m/s (issue 12: otherwise an
    NLP variable, and k~ free with it finds the k~ = 1 subject a gait)."""
    subjects = [geyer_subject("walks"), falling_subject(), geyer_subject("walks_too", 0.50)]
    fixed = {"kfit": dict(KFIT["kfit"], apex_speed_mps=1.097)}
    run = C.run_cohort(subjects, tmp_path, "kfit", variants=fixed, starts=1, progress=False)
    status = {k[0]: d["status"] for k, d in run.docs.items()}
    assert status["walks"] == status["walks_too"] == "solved"
    # a fit no start solved has a SPEC status (section 9), not "failed"
    assert status["falls"] in {"infeasible", "not_converged", "failed_verification"}
    table = CohortStore(tmp_path).read_results().set_index("subject_id")
    assert "start 0" in table.loc["falls", "reason"]
    assert not run.all_solved


def test_exception_in_a_fit_is_an_error_fit(tmp_path, monkeypatch):
    F = importlib.import_module("slipfit.fits.fitting.fit")  # the module (slipfit.fits.fitting.fit is also a function)
    real = F.fit

    def flaky(subject, **options):
        if subject.id == "boom":
            raise RuntimeError("synthetic crash")
        return real(subject, **options)

    monkeypatch.setattr(F, "fit", flaky)
    run = C.run_cohort([geyer_subject("boom"), geyer_subject("walks")], tmp_path, "kfit",
                       variants=KFIT, starts=1, progress=False, workers=1)
    docs = {k[0]: d for k, d in run.docs.items()}
    assert docs["boom"]["status"] == "error" and "RuntimeError: synthetic crash" in docs["boom"]["message"]
    assert "synthetic crash" in docs["boom"]["traceback"]
    assert docs["walks"]["status"] == "solved"


def test_timeout_is_recorded_and_refit_by_a_rerun(tmp_path):
    subjects = [geyer_subject("walks"), geyer_subject("walks_too", 0.50)]
    run = C.run_cohort(subjects, tmp_path, "kfit", variants=KFIT, starts=1, progress=False,
                       timeout_s=1e-3)
    assert {d["status"] for d in run.docs.values()} == {"timeout"}
    assert all("timeout" in d["message"] for d in run.docs.values())
    assert set(CohortStore(tmp_path).read_results().status) == {"timeout"}
    # a timeout is not final: the rerun (no budget) refits both, and a third run skips both
    run2 = C.run_cohort(subjects, tmp_path, "kfit", variants=KFIT, starts=1, progress=False)
    assert sorted(run2.fitted) == [("walks", "kfit"), ("walks_too", "kfit")]
    assert {d["status"] for d in run2.docs.values()} == {"solved"}
    run3 = C.run_cohort(subjects, tmp_path, "kfit", variants=KFIT, starts=1, progress=False)
    assert run3.fitted == [] and len(run3.skipped) == 2
    # ... unless the fit options changed
    run4 = C.run_cohort(subjects, tmp_path, "kfit", variants=KFIT, starts=2, progress=False,
                        subject_ids=["walks"])
    assert run4.fitted == [("walks", "kfit")]


def test_a_rerun_refits_a_subject_whose_data_changed(tmp_path):
    """Resume reuses a stored fit only for the same options AND the same subject data: a subject
    whose target was edited is refitted (to its new value), the unchanged one is reused."""
    subjects = [geyer_subject("same"), geyer_subject("edited")]
    run = C.run_cohort(subjects, tmp_path, "kfit", variants=KFIT, starts=1, progress=False)
    assert {d["status"] for d in run.docs.values()} == {"solved"}
    old = read_json_strict(CohortStore(tmp_path).fit_path("edited", "kfit"))
    edited = [geyer_subject("same"), geyer_subject("edited", 0.55)]
    run2 = C.run_cohort(edited, tmp_path, "kfit", variants=KFIT, starts=1, progress=False)
    assert run2.fitted == [("edited", "kfit")] and run2.skipped == [("same", "kfit")]
    new = read_json_strict(CohortStore(tmp_path).fit_path("edited", "kfit"))
    assert new["subject"]["targets"]["step_length"]["R"] == pytest.approx(0.55)
    # the fit follows its data: the model's step length moved from the old target to the new
    assert old["outputs_si"]["step_length"]["R"] == pytest.approx(0.514, rel=1e-3)
    assert new["outputs_si"]["step_length"]["R"] == pytest.approx(0.55, rel=1e-3)
    run3 = C.run_cohort(edited, tmp_path, "kfit", variants=KFIT, starts=1, progress=False)
    assert run3.fitted == [] and len(run3.skipped) == 2


@pytest.mark.parametrize("where", ["main", "thread"])
def test_call_with_timeout_stops_python_work(where):
    def busy():
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 5:
            sum(range(100))

    out = {}

    def job():
        t0 = time.perf_counter()
        try:
            B.call_with_timeout(busy, 0.2)
        except B.FitTimeout:
            out["stopped_after"] = time.perf_counter() - t0
        out["value"] = B.call_with_timeout(lambda: 42, 0.2)
        time.sleep(0.5)                        # no late exception once the call returned
        out["survived"] = True

    if where == "main":
        job()
    else:
        th = threading.Thread(target=job)
        th.start()
        th.join()
    assert out["stopped_after"] < 2 and out["value"] == (42, "alarm" if where == "main" else "thread")
    assert out["survived"]


# ---------------------------------------------------------------------- (b) kill and rerun
def _cli(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "slipfit", "cohort", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


def test_killed_batch_loses_nothing_and_rerun_fits_only_the_rest(tmp_path):
    csv = tmp_path / "subjects.csv"
    ids = ["g1", "g2", "g3", "g4"]
    rows = [Subject.from_dict(geyer_subject(sid, 0.50 + 0.01 * i)).to_row() for i, sid in enumerate(ids)]
    pd.DataFrame(rows).to_csv(csv, index=False)
    out = tmp_path / "out"
    args = [str(csv), "--models", "fixed", "--out", str(out), "--workers", "1", "--starts", "3",
            "--no-progress"]
    proc = _cli(args)
    fits_dir = out / "fits"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None and not list(fits_dir.glob("*.json")):
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in fits_dir.glob("*.json")}
    assert 1 <= len(before) < len(ids)
    assert all(read_json_strict(fits_dir / n)["status"] for n in before)     # complete, strict
    if (out / "results.csv").exists():     # the kill may land between a fit's JSON and the table
        assert set(CohortStore(out).read_results().subject_id) <= {n.split("__")[0] for n in before}

    proc = _cli(args)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode in (0, 1), stderr
    store = CohortStore(out)
    refit = {(e["subject_id"], e["model"]) for e in store.read_log() if e["run"] == 2}
    done_before = {n.split("__")[0] for n in before}
    assert refit == {(sid, "fixed") for sid in ids if sid not in done_before}
    for name, mtime in before.items():
        assert (fits_dir / name).stat().st_mtime_ns == mtime
    table = store.read_results()
    assert list(table.subject_id) == ids
    for _, row in table.iterrows():
        assert row.status == read_json_strict(store.fit_path(row.subject_id, "fixed"))["status"]
    runs = read_json_strict(out / "config.json")["runs"]
    assert len(runs) == 2 and runs[0]["finished"] is None and runs[1]["n_skipped"] == len(before)
    assert proc.returncode == (0 if (table.status == "solved").all() else 1)


def test_sigterm_stops_the_batch_with_exit_130_and_marks_the_run_interrupted(tmp_path):
    csv = tmp_path / "subjects.csv"
    ids = ["t1", "t2", "t3", "t4"]
    pd.DataFrame([Subject.from_dict(geyer_subject(sid, 0.50 + 0.01 * i)).to_row()
                  for i, sid in enumerate(ids)]).to_csv(csv, index=False)
    out = tmp_path / "out"
    proc = _cli([str(csv), "--models", "fixed", "--out", str(out), "--workers", "1", "--starts", "3",
                 "--no-progress"])
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None and not list((out / "fits").glob("*.json")):
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr
    run = read_json_strict(out / "config.json")["runs"][0]
    assert run["interrupted"] and run["finished"] and run["n_fitted"] < len(ids)
    assert len(CohortStore(out).read_results()) == run["n_fitted"]


# ---------------------------------------------------------------------- (g) bad input
def test_unknown_model_variant_names_it(tmp_path):
    with pytest.raises(ValueError, match="omega3"):
        C.run_cohort("stroke", tmp_path, "omega2,omega3", progress=False)


def test_unknown_subject_id_names_it(tmp_path):
    with pytest.raises(ValueError, match="stroke_99"):
        C.run_cohort("stroke", tmp_path, "omega2", subject_ids="stroke_01,stroke_99", progress=False)


def test_missing_csv_column_names_it(tmp_path):
    row = Subject.from_dict(geyer_subject("g1")).to_row().drop("mass_kg")
    csv = tmp_path / "s.csv"
    pd.DataFrame([row]).to_csv(csv, index=False)
    with pytest.raises(ValueError, match="mass_kg"):
        C.run_cohort(csv, tmp_path / "out", "fixed", progress=False)


def test_cli_exit_code_2_names_the_bad_value(tmp_path, capsys):
    from slipfit.cli import main

    assert main(["cohort", "stroke", "--models", "omega9", "--out", str(tmp_path), "--no-progress"]) == 2
    assert "omega9" in capsys.readouterr().err
    assert main(["cohort", str(tmp_path / "none.csv"), "--out", str(tmp_path), "--no-progress"]) == 2
    assert "none.csv" in capsys.readouterr().err
    assert main(["cohort", "stroke", "--out", str(tmp_path), "--timeout", "-1", "--no-progress"]) == 2
    assert "timeout" in capsys.readouterr().err
    assert not (tmp_path / "fits").exists()


# ---------------------------------------------------------------------- options and store
def test_every_variant_gives_valid_options_for_every_stroke_subject():
    for s in stroke_cohort():
        for variant in C.VARIANTS:
            opts = C.subject_options(s, variant, starts=2, seed=3)
            cfg = resolve_config(s, opts)          # raises on an invalid combination
            if variant == C.FIT_DEFAULTS_VARIANT:  # the fit's own defaults: nothing of its own
                assert not {"model", "free", "targets"} & set(opts)
            else:
                assert all("." in f or f == "apex_speed" for f in cfg.free)
            assert opts["params"]["td_angle"] == s.params["td_angle"]    # the subject's own wins
            assert opts["seed"] == C.subject_seed(s.id, 3)
    seeds = {C.subject_seed(s.id) for s in stroke_cohort()}
    assert len(seeds) == 15
    # a subject's seed depends on the batch seed and its id only, not on the other subjects
    alone = C.build_tasks([stroke_cohort()[0]], ["omega2"], starts=1)[0].options["seed"]
    assert alone == C.subject_seed("stroke_01") != C.subject_seed("stroke_01", 1)


def test_store_writes_strict_json_and_compares_options(tmp_path):
    store = CohortStore(tmp_path)
    # a final fit ("failed": no solution to check; a "solved" one must carry a solution, see
    # test_errors_store.py)
    doc = {"subject_id": "a/b", "model_variant": "m", "status": "failed", "message": "no start solved",
           "fit_options": {"starts": 1}, "x": float("nan"), "y": [float("inf"), 1.0]}
    path = store.write_fit(doc)
    assert path.name == "a_b__m.json"
    back = read_json_strict(path)
    assert back["x"] is None and back["y"] == [None, 1.0]
    assert store.is_done("a/b", "m", {"starts": 1}) and not store.is_done("a/b", "m", {"starts": 2})
    write_json_atomic(tmp_path / "t.json", {"a": 1})
    assert read_json_strict(tmp_path / "t.json") == {"a": 1}
