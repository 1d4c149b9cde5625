"""The installed CLI: ``python -m slipfit`` (SPEC section 9)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

SPEC_RESULT_KEYS = {"status", "message", "params", "apex", "events", "outputs", "outputs_si",
                    "periodicity_residual", "solver"}
APEX_KEYS = {"leg", "dx", "y", "vx", "cop_progress", "cop_speed", "theta_td"}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slipfit", *args], capture_output=True, text=True,
                          timeout=120)


def test_help_exits_zero():
    r = run("--help")
    assert r.returncode == 0 and "simulate" in r.stdout


def test_simulate_writes_result(tmp_path):
    case = {"model": {"cop": "tan", "legs": ["R", "L"], "symmetric": True},
            "params": {"k": 25.5, "td_angle": 0.366519142918809, "d": 0.15, "n_gamma": 4},
            "apex": {"leg": "R", "dx": 0.0, "y": 0.975235452419819, "vx": 0.3},
            "subject": {"mass_kg": 70.0, "leg_length_m": 0.95}}
    path, out = tmp_path / "case.json", tmp_path / "result.json"
    path.write_text(json.dumps(case))
    r = run("simulate", str(path), "--steps", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "speed" in r.stdout and "cadence" in r.stdout
    res = json.loads(out.read_text())
    assert SPEC_RESULT_KEYS <= set(res)
    assert res["status"] == "simulated"
    assert set(res["apex"]) == APEX_KEYS
    kinds = [(e["kind"], e["leg"]) for e in res["events"]]
    assert kinds == [("APEX", "R"), ("TD", "L"), ("LO", "R"), ("APEX", "L"), ("TD", "R"),
                     ("LO", "L"), ("APEX", "R")]
    assert all(set(e) == {"leg", "kind", "t", "p"} for e in res["events"])
    assert res["periodicity_residual"] < 1e-7
    assert res["outputs"]["cop_displacement"]["R"] == pytest.approx(0.15, abs=1e-6)
    assert res["outputs_si"]["cop_displacement"]["R"] == pytest.approx(0.15 * 0.95, abs=1e-6)


def test_simulate_exit_codes(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"params": {"k": -2}, "apex": {"dx": 0, "y": 0.97, "vx": 0.3}}))
    r = run("simulate", str(bad))
    assert r.returncode == 2 and "k.R" in r.stderr
    fall = tmp_path / "fall.json"
    fall.write_text(json.dumps({"params": {"k": 17.8, "td_angle": 0.37},
                                "apex": {"dx": 0, "y": 0.99, "vx": 1.5}}))
    out = tmp_path / "fall_result.json"
    r = run("simulate", str(fall), "--out", str(out))
    assert r.returncode == 1 and "flight phase" in r.stdout
    assert json.loads(out.read_text())["status"] == "fell"
    r = run("simulate", str(tmp_path / "missing.json"))
    assert r.returncode == 2 and "not found" in r.stderr
