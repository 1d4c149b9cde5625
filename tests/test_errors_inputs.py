"""Issue #15: every bad input of the issue gives ONE line naming the field or file and the value
(CLI: exit 2, no traceback; API: status invalid_input or ValueError), before any computation."""
from __future__ import annotations

import copy
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import slipfit
from slipfit.cli import main
from slipfit.fits.subjects.datasets import stroke_cohort
from slipfit.models.units import G

GOOD_CASE = {"model": {"cop": "fixed", "touchdown": "angle"}, "params": {"k": 17.8, "td_angle": 0.37},
             "apex_speed": 0.35, "apex": {"dx": 0.0, "y": 0.97, "vx": 0.35}}


def base_subject() -> dict:
    """A valid subject (thesis Table 4.1/4.2, stroke_01) as a SUBJECT dict."""
    return stroke_cohort()[0].to_dict()


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    """Run ``slipfit *argv`` in this process; no traceback may reach stderr."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        code = exc.code
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err, cap.err
    return code, cap.out, cap.err


def one_error(code: int, err: str, command: str, *needles: str) -> str:
    """The one error line of ``slipfit <command>``: exit 2, last line of stderr, naming needles."""
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1 and lines[-1] == errors[0], err
    line = errors[0]
    assert line.startswith(f"slipfit {command}: error: "), line
    for n in needles:
        assert n in line, (n, line)
    return line


def write(tmp_path: Path, name: str, obj) -> Path:
    p = tmp_path / name
    if isinstance(obj, bytes):
        p.write_bytes(obj)
    else:
        p.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return p


@pytest.fixture
def readonly_dir(tmp_path) -> Path:
    """A folder this process cannot write in (chmod 555; as root, /sys, which refuses new files)."""
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    for cand in (d, Path("/sys")):
        try:
            fd, name = tempfile.mkstemp(dir=cand)
        except OSError:
            yield cand
            d.chmod(0o755)
            return
        os.close(fd)
        os.unlink(name)
    d.chmod(0o755)
    pytest.skip("no folder this process cannot write in")


# ------------------------------------------------------------------------ files
def test_ingest_a_missing_file(capsys, tmp_path):
    code, _, err = cli(capsys, "ingest", "nope.mot", "--mass", "70", "--out", tmp_path / "s.json")
    one_error(code, err, "ingest", "nope.mot", "not found")


def test_a_folder_or_a_non_utf8_file_as_case(capsys, tmp_path):
    for command in ("solve", "simulate"):
        one_error(*cli(capsys, command, tmp_path)[::2], command, str(tmp_path), "folder")
        bad = write(tmp_path, "latin1.json", "{\"apex_speed\": 0.3, \"x\": \"\xe9\"}".encode("latin-1"))
        one_error(*cli(capsys, command, bad)[::2], command, "latin1.json", "UTF-8", "0xe9")
        trunc = write(tmp_path, "trunc.json", '{"apex_speed": 0.3, "params": {"k"')
        one_error(*cli(capsys, command, trunc)[::2], command, "trunc.json", "not valid JSON", "line 1")


# ------------------------------------------------------------------------ wrong types
TYPE_CASES = [
    ({"model": {"legs": 5}, "apex_speed": 0.3}, "model.legs = 5"),
    ({"model": {}, "params": [1, 2], "apex_speed": 0.3}, "params = [1, 2]"),
    ({"free": 5, "apex_speed": 0.3}, "free = 5"),
    ({"apex_speed": 0.3, "subject": {"mass_kg": [70], "leg_length_m": 1.0}}, "subject.mass_kg = [70]"),
    ({"apex_speed": 0.3, "subject": {"mass_kg": "abc", "leg_length_m": 1.0}}, "subject.mass_kg = 'abc'"),
    ({"apex_speed": 0.3, "apex": "high"}, "apex = 'high'"),
    ({"model": ["fixed"], "apex_speed": 0.3}, "model = ['fixed']"),
    ({**GOOD_CASE, "free": {"k": 1}}, "free = {'k': 1}"),
    ({**GOOD_CASE, "model": {"legs": {"R": 1, "L": 2}}}, "model.legs = {'R': 1, 'L': 2}"),
    ({**GOOD_CASE, "params": {"k": {"R": "stiff", "L": 17.8}}}, "params.k.R = 'stiff'"),
    ({**GOOD_CASE, "options": {"n_intervals": 10}}, "unknown field 'options'"),
    ({**GOOD_CASE, "subject": {"mass_kg": 70, "leg_length_m": 0.9, "height_m": 1.7}},
     "subject: unknown field 'height_m'"),
    ({**GOOD_CASE, "subject": {"mass_kg": 70, "leg_length_m": 1e6}}, "subject.leg_length_m = 1e+06 m"),
]


@pytest.mark.parametrize("case,needle", TYPE_CASES, ids=[n for _, n in TYPE_CASES])
def test_wrong_types_name_the_field_api(case, needle):
    for fn in (slipfit.solve, slipfit.simulate):
        res = fn(copy.deepcopy(case))
        assert res["status"] == "invalid_input" and needle in res["message"], (fn, res["message"])
        assert "\n" not in res["message"]


@pytest.mark.parametrize("case,needle", TYPE_CASES[:7], ids=[n for _, n in TYPE_CASES[:7]])
def test_wrong_types_name_the_field_cli(capsys, tmp_path, case, needle):
    f = write(tmp_path, "case.json", case)
    for command in ("solve", "simulate"):
        out = tmp_path / f"{command}.json"
        code, _, err = cli(capsys, command, f, "--out", out)
        one_error(code, err, command, "case.json", needle)
        assert json.loads(out.read_text())["status"] == "invalid_input"  # the RESULT is written


def test_apex_high_no_longer_lists_its_letters():
    msg = slipfit.solve({"apex_speed": 0.3, "apex": "high"})["message"]
    assert "must be an object" in msg and "'g'" not in msg


# ------------------------------------------------------------------------ mesh sizes
@pytest.mark.parametrize("n", ["0", "-3", "100000"])
def test_intervals_out_of_range(capsys, n):
    code, _, err = cli(capsys, "solve", "builtin:omega2", "--intervals", n)
    one_error(code, err, "solve", f"--intervals {n}", "1-200")
    res = slipfit.solve(GOOD_CASE, n_intervals=int(n))
    assert res["status"] == "invalid_input" and f"n_intervals = {n}" in res["message"]


def test_a_bad_option_is_one_line(capsys):
    code, _, err = cli(capsys, "solve", "builtin:omega2", "--intervals", "many")
    one_error(code, err, "solve", "--intervals", "'many'")
    assert slipfit.solve(GOOD_CASE, n_intervals="8")["message"] == \
        "n_intervals = '8' must be an integer (got a string)"


# ------------------------------------------------------------------------ --out
def _no_computation(monkeypatch):
    """Make every computation fail the test: --out must be refused before any of them."""
    import importlib

    fitmod, ingmod, simmod, solmod = (importlib.import_module(f"slipfit.{m}") for m in (
        "fits.fitting.fit", "fits.ingest.pipeline", "models.simulate", "ocp.solve"))

    def boom(*a, **k):
        raise AssertionError("computed before checking --out")

    for mod, name in ((fitmod, "fit"), (solmod, "solve"), (simmod, "simulate_case"), (ingmod, "ingest")):
        monkeypatch.setattr(mod, name, boom)
    import slipfit.commands.ingest as ingcmd

    monkeypatch.setattr(ingcmd, "ingest", boom)


def test_out_refused_before_computing(capsys, tmp_path, monkeypatch, readonly_dir):
    _no_computation(monkeypatch)
    subj = write(tmp_path, "S.json", base_subject())
    case = write(tmp_path, "case.json", GOOD_CASE)
    mot = write(tmp_path, "t.mot", "x")
    for target, why in ((Path("/nonexistent/f.json"), "does not exist"),
                        (readonly_dir / "f.json", "cannot write"),
                        (tmp_path, "is a folder")):
        for argv, command in ((["fit", subj], "fit"), (["solve", case], "solve"),
                              (["simulate", case], "simulate"),
                              (["ingest", mot, "--mass", "70"], "ingest")):
            code, _, err = cli(capsys, *argv, "--out", target)
            one_error(code, err, command, "--out", str(target), why)
    a_file = write(tmp_path, "a_file", "x")
    for target, why in ((Path("/nonexistent/deeper/DIR"), "does not exist"),
                        (readonly_dir / "DIR", "cannot"), (a_file, "is a file")):
        code, _, err = cli(capsys, "cohort", "stroke", "--out", target, "--workers", "1")
        one_error(code, err, "cohort", "--out", str(target), why)


def test_fit_out_into_missing_folder_subprocess(tmp_path):
    """The issue's command in a real process: refused at once (no fit), one line, exit 2."""
    subj = write(tmp_path, "S.json", base_subject())
    r = subprocess.run([sys.executable, "-m", "slipfit", "fit", str(subj), "--out", "/nonexistent/f.json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip() == "slipfit fit: error: --out /nonexistent/f.json: the folder /nonexistent " \
                               "does not exist"


# ------------------------------------------------------------------------ subjects
def _subject_with(**changes) -> dict:
    s = base_subject()
    for key, value in changes.items():
        node, *path = key.split("__")
        target = s
        for p in [node, *path][:-1]:
            target = target[p]
        target[([node, *path])[-1]] = value
    return s


def _grf(fy_n: np.ndarray, unit: str = "N", t_end: float = 0.6) -> dict:
    t = np.linspace(0.0, t_end, len(fy_n))
    return {"t": t.tolist(), "fy": fy_n.tolist(), "fx": (0.1 * fy_n * np.cos(np.pi * t / t_end)).tolist(),
            "unit": unit}


HUMP = np.sin(np.linspace(0.0, np.pi, 41))
BW70 = 73.7 * G  # stroke_01's body weight, N

SUBJECT_CASES = [
    (dict(mass_kg="abc"), "mass_kg = 'abc'"),
    (dict(mass_kg=[70]), "mass_kg = [70]"),
    (dict(leg_length_m=1e6), "leg_length_m = 1e+06 m"),
    (dict(height_m=1.8), "unknown field 'height_m'"),
    (dict(free={"k": True}), "free = {'k': True}"),
    (dict(legs={"MP": 1, "LP": 2}), "legs = {'MP': 1, 'LP': 2}"),
    (dict(model=["omega2"]), "model = ['omega2']"),
    (dict(targets__step_length={"MP": 50.0, "LP": 0.61}), "targets.step_length.MP = 50 m"),
    (dict(targets__single_support={"MP": 5.0, "LP": 0.46}), "targets.single_support.MP = 5 s"),
    (dict(speed_mps=9.0), "speed_mps = 9 m/s"),
    (dict(grf={"MP": _grf(-1.1 * BW70 * HUMP)}), "grf.MP.fy: the vertical force is never positive"),
    (dict(grf={"MP": _grf(5.0 * BW70 * HUMP)}), "grf.MP.fy peaks at"),
    (dict(grf={"MP": _grf(1.1 * BW70 * HUMP, unit="BW")}), "labelled 'BW'"),
    (dict(grf={"MP": _grf(1.1 * HUMP, unit="N")}), "labelled 'N'"),
]


@pytest.mark.parametrize("change,needle", SUBJECT_CASES, ids=[n for _, n in SUBJECT_CASES])
def test_bad_subjects_api_and_cli(capsys, tmp_path, change, needle):
    s = _subject_with(**change)
    with pytest.raises(ValueError) as exc:
        slipfit.fit(copy.deepcopy(s), starts=1)
    assert needle in str(exc.value) and "\n" not in str(exc.value)
    f = write(tmp_path, "S.json", s)
    code, _, err = cli(capsys, "fit", f, "--starts", "1")
    one_error(code, err, "fit", "S.json", needle)


def test_limit_names_the_rule():
    s = _subject_with(targets__step_length={"MP": 50.0, "LP": 0.61})
    with pytest.raises(ValueError, match=r"46\.3 leg lengths .*STEP_LENGTH_L0"):
        slipfit.fit(s)
    s = _subject_with(speed_mps=9.0)
    with pytest.raises(ValueError, match=r"Froude number v\^2/\(g l0\) = 7\.6"):
        slipfit.fit(s)
    with pytest.raises(ValueError, match="STANCE_TRAVEL_L0"):
        slipfit.fit(_subject_with(targets__single_support={"MP": 5.0, "LP": 0.46}))


def test_grf_in_newtons_labelled_bw_says_so():
    s = _subject_with(grf={"MP": _grf(1.1 * BW70 * HUMP, unit="BW")})
    with pytest.raises(ValueError, match=r"look like newtons .* = 1\.1 BW .*give unit \"N\""):
        slipfit.fit(s)


def test_unknown_fit_options_and_types():
    s = base_subject()
    with pytest.raises(ValueError, match="unknown fit option 'strats'"):
        slipfit.fit(s, strats=3)
    with pytest.raises(ValueError, match="starts = 'many' must be an integer"):
        slipfit.fit(s, starts="many")
    with pytest.raises(ValueError, match=r"n_intervals = 0 shooting intervals per phase is outside"):
        slipfit.fit(s, solve_options={"n_intervals": 0})


# ------------------------------------------------------------------------ ingest
def _treadmill(real_data_dir, need_file) -> list[str]:
    d = real_data_dir / "opensim_subject01_treadmill"
    return [str(need_file(d / "subject01_walk1_grf_2p5s.mot")), str(need_file(d / "subject01_walk1_grf.xml"))]


def test_treadmill_without_belt_speed(capsys, tmp_path, real_data_dir, need_file):
    files = _treadmill(real_data_dir, need_file)
    code, _, err = cli(capsys, "ingest", *files, "--mass", "72", "--out", tmp_path / "s.json")
    one_error(code, err, "ingest", "COP travels backwards", "--belt-speed")
    assert not (tmp_path / "s.json").exists()


@pytest.mark.parametrize("argv,needle", [(["--belt-speed", "-1"], "--belt-speed = -1 m/s"),
                                          (["--belt-speed", "50"], "--belt-speed = 50 m/s"),
                                          (["--leg-length", "10"], "--leg-length = 10 m"),
                                          (["--mass", "-70"], "--mass -70")])
def test_ingest_numbers_refused_before_reading(capsys, tmp_path, monkeypatch, real_data_dir,
                                               need_file, argv, needle):
    _no_computation(monkeypatch)
    files = _treadmill(real_data_dir, need_file)
    args = ["--mass", "72", *argv] if argv[0] != "--mass" else argv
    code, _, err = cli(capsys, "ingest", *files, *args, "--out", tmp_path / "s.json")
    one_error(code, err, "ingest", needle)


def test_ingest_api_refuses_a_negative_belt_speed(real_data_dir, need_file):
    from slipfit.fits.ingest import ingest

    with pytest.raises(ValueError, match="belt_speed = -1 m/s"):
        ingest(_treadmill(real_data_dir, need_file), 72.0, belt_speed=-1.0)


def test_treadmill_with_its_belt_speed_walks_forward(tmp_path, real_data_dir, need_file):
    """The check is not a blanket refusal: with the belt speed (README: ~1.13 m/s from the foot
    markers) the same file ingests, with forward COP travel and positive steps."""
    from slipfit.fits.ingest import ingest

    with pytest.warns(Warning):
        s = ingest(_treadmill(real_data_dir, need_file), 72.0, belt_speed=1.13)
    assert all(v > 0 for v in s["targets"]["step_length"].values())
    assert all(v > 0 for v in s["targets"]["cop_displacement"].values())


# ------------------------------------------------------------------------ cohort CSV
def test_cohort_csv_blames_row_2(capsys, tmp_path):
    import pandas as pd

    df = pd.DataFrame([s.to_row() for s in stroke_cohort()[:3]]).astype(object)
    df.loc[1, "mass_kg"] = "abc"
    df.to_csv(tmp_path / "c.csv", index=False)
    code, _, err = cli(capsys, "cohort", tmp_path / "c.csv", "--out", tmp_path / "out", "--workers", "1")
    one_error(code, err, "cohort", "row 2 (line 3, id 'stroke_02')", "column mass_kg", "'abc'")
    df = pd.DataFrame([s.to_row() for s in stroke_cohort()[:3]]).astype(object)
    df.loc[1, "target.step_length.MP"] = "0,64"
    df.to_csv(tmp_path / "c.csv", index=False)
    code, _, err = cli(capsys, "cohort", tmp_path / "c.csv", "--out", tmp_path / "out", "--workers", "1")
    one_error(code, err, "cohort", "row 2", "column target.step_length.MP", "'0,64'")


# ------------------------------------------------------------------------ the boundary
def test_internal_errors_ask_for_a_report(capsys, monkeypatch):
    import importlib

    solmod = importlib.import_module("slipfit.ocp.solve")

    def bug(*a, **k):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(solmod, "solve", bug)
    code = main(["solve", "builtin:omega2"])
    err = capsys.readouterr().err
    assert code == 70 and "Traceback" in err and "please report" in err and slipfit.__version__ in err


def test_debug_shows_the_traceback_of_an_input_error(capsys, tmp_path):
    f = write(tmp_path, "case.json", {"free": 5, "apex_speed": 0.3})
    assert main(["--debug", "solve", str(f)]) == 2
    assert "Traceback" in capsys.readouterr().err
    assert main(["solve", str(f), "--debug"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["fit"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.strip().splitlines()) == 1 and "usage" not in err
    assert err.startswith("slipfit fit: error: the following arguments are required: SUBJECT.json")


# ------------------------------------------------------------------------ progress
def test_a_fit_reports_each_start_as_it_finishes(capsys, tmp_path):
    geyer = {"id": "g", "mass_kg": 80.0, "leg_length_m": 1.0, "legs": ["R", "L"], "speed_mps": 1.097,
             "targets": {"step_length": {"R": 0.514, "L": 0.514}},
             "model": {"cop": "fixed", "symmetric": True}, "params": {"k": 17.8, "td_angle": 0.3665}}
    seen = []
    res = slipfit.fit(geyer, free=["k"], targets=["step_length"], start_box=1.0, starts=3,
                      identifiability=False, progress=seen.append)
    assert [r.index for r in seen] == [s["index"] for s in res["starts"]] == [0, 1, 2]
    assert "progress" not in res["config"]   # not part of what the fit was run with
    # the CLI's bar is on stderr only for a terminal: captured stderr is not one, so no bar
    f = write(tmp_path, "g.json", geyer)
    code, out, err = cli(capsys, "fit", f, "--starts", "2", "--free", "k")
    assert code == 0 and "status: solved" in out and "fit:" not in err


def test_found_by_the_fuzz_suite_an_apex_the_laws_cannot_start_from():
    """tan under VBLA needs the start stance's touchdown angle: solve() said so by raising."""
    case = {"model": {"cop": "tan", "touchdown": "vbla", "legs": ["R", "L"], "symmetric": False},
            "params": {"k": 10.0, "rho": 0.5, "d": 0.25, "n_gamma": 3.0}, "energy": 1.0,
            "apex": {"leg": "R", "dx": 0.0, "y": 1.0, "vx": 0.5}}
    for fn in (slipfit.solve, slipfit.simulate):
        res = fn(copy.deepcopy(case))
        assert res["status"] == "invalid_input" and res["message"].startswith("apex.theta_td is missing")
