"""Issue #15: a store that two runs cannot corrupt.

- One writer per folder: a second batch into a folder another process is writing is refused
  (StoreLocked; ``slipfit cohort``: one line, exit 2), the first's files untouched; the lock of a
  process that is gone (killed) does not block, and the taker-over says whose it was.
- Fit JSONs are checked when read: a truncated or junk file, or a results.csv row without its
  JSON, is reported, never counted as solved, and refitted by a rerun.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from _cohort_subjects import KFIT, geyer_subject

from slipfit.cli import main
from slipfit.fits import cohort as C
from slipfit.fits.cohort.store import (CohortStore, StoreLock, StoreLocked, check_fit_doc,
                                       load_store, read_fit_json)



SUBJECTS = [geyer_subject("g1"), geyer_subject("g2", 0.55)]


def run(out: Path, **kw):
    return C.run_cohort(SUBJECTS, out, "kfit", variants=KFIT, workers=1, starts=1, progress=False,
                        summary=False, **kw)


@pytest.fixture(scope="module")
def store_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("kfit")
    res = run(out)
    assert res.all_solved, res.statuses
    return out


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


# ------------------------------------------------------------------------------ the lock
HOLD = """
import sys, time
from slipfit.fits.cohort.store import StoreLock
lock = StoreLock(sys.argv[1]).acquire()
print("locked", flush=True)
time.sleep(120)
"""


def _holder(d: Path) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(d)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_a_second_writer_is_refused_and_a_dead_ones_lock_taken_over(tmp_path, capsys):
    d = tmp_path / "store"
    first = _holder(d)
    try:
        with pytest.raises(StoreLocked, match=rf"pid {first.pid} on host"):
            StoreLock(d).acquire()
        with pytest.raises(StoreLocked):
            run(d)
        assert sorted(p.name for p in d.iterdir()) == ["cohort.lock"]   # nothing written
        code = main(["cohort", "stroke", "--out", str(d), "--workers", "1", "--starts", "1"])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert err.startswith(f"slipfit cohort: error: {d}: another slipfit cohort is writing this "
                              f"folder: pid {first.pid}")
    finally:
        first.send_signal(signal.SIGKILL)  # no clean-up: its lock file stays, naming it
        first.wait()
    assert json.loads((d / "cohort.lock").read_text())["pid"] == first.pid
    lock = StoreLock(d).acquire()
    try:
        assert lock.note and f"pid {first.pid}" in lock.note and "no longer running" in lock.note
        assert json.loads((d / "cohort.lock").read_text())["pid"] == os.getpid()
    finally:
        lock.release()
    assert (d / "cohort.lock").read_text() == ""   # released: nobody holds it


def test_two_concurrent_cohort_runs(tmp_path):
    """Two ``slipfit cohort`` processes into one folder: the second is refused while the first
    goes on, and the first's fits, log and config record are complete."""
    csv = tmp_path / "subjects.csv"
    from slipfit.fits.subjects.subject import Subject

    pd.DataFrame([Subject.from_dict(s).to_row() for s in SUBJECTS]).to_csv(csv, index=False)
    d = tmp_path / "out"
    argv = [sys.executable, "-m", "slipfit", "cohort", str(csv), "--models", "fixed", "--out", str(d),
            "--workers", "1", "--starts", "1", "--no-progress"]
    # the first run with 8 starts a subject: with 1 its two fits (seconds each on an idle
    # machine) could end before the second process had imported slipfit, which then ran normally
    first = subprocess.Popen([*argv, "--starts", "8"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while not (d / "cohort.lock").is_file() or not (d / "cohort.lock").read_text():
            assert first.poll() is None and time.time() < deadline, first.communicate()
            time.sleep(0.05)
        second = subprocess.run(argv, capture_output=True, text=True, timeout=120)
        running = first.poll() is None
    finally:
        out, err = first.communicate(timeout=600)
    assert second.returncode == 2 and len(second.stderr.strip().splitlines()) == 1, second.stderr
    assert "another slipfit cohort is writing this folder" in second.stderr
    assert f"pid {first.pid}" in second.stderr
    assert running, "the first run ended before the second tried: the test proves nothing"
    assert first.returncode in (0, 1), err
    config = json.loads((d / "config.json").read_text())
    assert len(config["runs"]) == 1 and config["runs"][0]["n_fitted"] == 2
    assert len(CohortStore(d).read_log()) == 2
    assert sorted(p.name for p in (d / "fits").glob("*.json")) == ["g1__fixed.json", "g2__fixed.json"]


# ------------------------------------------------------------------------------ fit JSONs read back
def test_check_fit_doc():
    assert check_fit_doc([]) == "not a JSON object (a list)"
    assert "missing" in check_fit_doc({"status": "solved"})
    base = {"status": "solved", "message": "", "subject_id": "a", "model_variant": "m"}
    assert check_fit_doc(base) == "a solved fit without 'model'"
    assert "not one of" in check_fit_doc({**base, "status": "fine"})
    assert check_fit_doc({**base, "status": "failed"}) is None
    bad = {**base, "model": {"cop": "fixed"}, "params": {"k": -1}, "apex": {"dx": 0, "y": 1, "vx": 0.3},
           "outputs": {}}
    assert "does not parse" in check_fit_doc(bad) and "k.R" in check_fit_doc(bad)


def test_corrupt_fits_are_reported_never_solved_and_refitted(store_dir, tmp_path, capsys):
    d = _copy(store_dir, tmp_path / "s")
    g1, g2 = d / "fits" / "g1__kfit.json", d / "fits" / "g2__kfit.json"
    text = g1.read_text()
    g1.write_text(text[: len(text) // 2])                      # truncated mid-write
    g2.write_text(json.dumps({"status": "solved", "subject_id": "g2"}))   # junk
    assert read_fit_json(g1)[1].startswith("cannot read g1__kfit.json")
    assert "not a valid fit" in read_fit_json(g2)[1]
    # results.csv still says "solved" for both: the reader must not believe it
    assert set(CohortStore(d).read_results().status) == {"solved"}
    fits = load_store(d)
    assert [(f.subject_id, f.status) for f in fits] == [("g1", "unreadable"), ("g2", "unreadable")]
    assert not any(f.solved for f in fits) and all(f.reason for f in fits)
    res = run(d)
    assert sorted(res.fitted) == [("g1", "kfit"), ("g2", "kfit")] and res.skipped == []
    assert set(res.problems) == {"g1__kfit.json", "g2__kfit.json"}
    assert res.all_solved and all(f.solved for f in load_store(d))
    config = json.loads((d / "config.json").read_text())
    assert set(config["runs"][-1]["unreadable_fits"]) == {"g1__kfit.json", "g2__kfit.json"}


def test_a_results_row_without_its_json_is_not_solved(store_dir, tmp_path):
    d = _copy(store_dir, tmp_path / "s")
    (d / "fits" / "g2__kfit.json").unlink()
    by_id = {f.subject_id: f for f in load_store(d)}
    assert by_id["g2"].status == "unreadable" and "results.csv row only" in by_id["g2"].reason
    assert by_id["g1"].status == "solved" and by_id["g1"].solved


def test_report_counts_no_corrupt_fit_as_solved(store_dir, tmp_path, capsys):
    d = _copy(store_dir, tmp_path / "s")
    g1 = d / "fits" / "g1__kfit.json"
    g1.write_text(g1.read_text()[:100])
    code = main(["report", str(d), "--no-map"])
    out = capsys.readouterr().out
    assert code == 0 and "2 fits (1 solved)" in out
    md = (d / "report.md").read_text()
    assert "| g1 | kfit | unreadable |" in md
