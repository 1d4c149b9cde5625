"""Fit quality warnings (slipfit.fits.fitting.quality): a solved fit that misses its data or
walks implausibly says so, by name; each gait warning is checked against an independent
computation of the same quantity (the scipy walker of tests/_slip_synth.py, no slipfit code)."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import slipfit
from slipfit.fits.fitting.quality import LARGE_ERROR_PCT, POOR_R2, quality_warnings, resimulate
from slipfit.models import plausibility as pl
from slipfit.ocp.cases import ALL_CASES, geyer_2006_case

from _slip_synth import Walker  # registered by conftest.py


def codes(ws) -> list[str]:
    return [w["code"] for w in ws]


def independent_own_stance_min_fy(res: dict) -> float:
    """Min vertical GRF of a leg in its own single support of the solved fixed-pivot gait in
    ``res``, from the independent walker started at the same apex (one step: its two single
    supports are the stance leg's before touchdown and the other leg's after lift-off)."""
    p = res["params"]
    w = Walker(k=p["k"], th_td=p["td_angle"])
    apex = res["apex"]
    s = w.step(0.0, [0.0, apex["y"], apex["vx"], 0.0], -apex["dx"], dense=True)
    lows = []
    for t0, t1, sol, legs in s["segs"]:
        if len(legs) != 1:
            continue
        (_, p_leg), = legs
        z = sol(np.linspace(t0, t1, 4001))
        l = np.hypot(z[0] - p_leg, z[1])
        lows.append(float(np.min(w.k["R"] * (1 - l) * z[1] / l)))
    return min(lows)


@pytest.mark.parametrize("energy", [1.03, 1.06])
def test_leg_unloaded_in_its_own_single_support(energy):
    case = geyer_2006_case()
    case["energy"] = energy   # faster: the mid-stance dip of the vertical force deepens
    res = slipfit.solve(case)
    assert res["status"] == "solved", res["message"]
    truth = independent_own_stance_min_fy(res)
    ws = quality_warnings(res)
    warned = "leg_unloaded" in codes(ws)
    assert warned == (truth < pl.OWN_STANCE_FY_BW.warn_below), (truth, ws)
    if warned:
        msg = next(w["message"] for w in ws if w["code"] == "leg_unloaded")
        assert f"R {truth:.2f} BW" in msg and f"L {truth:.2f} BW" in msg


@pytest.mark.parametrize("mu,expect", [(-0.2, "cop_backwards"), (0.1, None), (0.6, "cop_off_foot")])
def test_cop_travel_under_the_foot(mu, expect):
    case = copy.deepcopy(ALL_CASES["omega2"]())
    case["params"]["mu"] = mu
    res = slipfit.solve(case)
    assert res["status"] == "solved", res["message"]
    # independent: omega2 is p - p(TD) = mu (theta + theta_td); the travel of a stance is mu times
    # the leg's sweep from touchdown to lift-off (SPEC section 4)
    out = res["outputs"]
    sweep = {leg: out["theta_lo"][leg] + out["theta_td"][leg] for leg in out["theta_td"]}
    travel = {leg: mu * s for leg, s in sweep.items()}
    assert travel == pytest.approx(out["cop_displacement"], rel=1e-6)
    got = [c for c in codes(quality_warnings(res)) if c.startswith("cop")]
    assert got == ([expect] if expect else []), (travel, got)


def test_touchdown_angles_beyond_the_walking_range():
    case = geyer_2006_case()
    ws = codes(quality_warnings(slipfit.solve(case)))
    assert "td_angle_range" not in ws          # Geyer's 21 deg is a walking gait (SPEC sec. 8)
    case["params"].update(td_angle=math.radians(27.0), k=20.0)
    case["energy"] = 1.03
    res = slipfit.solve(case)
    assert res["status"] == "solved", res["message"]
    assert math.degrees(res["outputs"]["theta_td"]["R"]) == pytest.approx(27.0)
    ws = quality_warnings(res)
    assert "td_angle_range" in codes(ws) and "R 27.0 deg" in ws[codes(ws).index("td_angle_range")]["message"]


def _doc(**extra) -> dict:
    res = slipfit.solve(ALL_CASES["omega1"]())
    assert res["status"] == "solved"
    return {**res, **extra}


def test_data_warnings_follow_their_thresholds():
    clean = _doc(errors_pct={"step_length": {"R": LARGE_ERROR_PCT - 1, "L": 3.0}},
                 r2={"R": {"fy": POOR_R2 + 0.1}})
    assert codes(quality_warnings(clean)) == []
    bad = _doc(errors_pct={"step_length": {"R": LARGE_ERROR_PCT + 5, "L": 3.0}, "speed": 56.0},
               r2={"R": {"fy": 0.0, "fx": 0.9}},
               at_bounds=[{"param": "k.R", "value": 1000.0, "bound": 1000.0, "side": "upper"},
                          {"param": "td_angle.L", "value": 0.61, "bound": 0.61, "side": "upper"}],
               dof={"free": ["k", "td_angle"], "n_data": 2, "overdetermined": False})
    ws = {w["code"]: w["message"] for w in quality_warnings(bad)}
    assert set(ws) == {"large_errors", "poor_curve_fit", "at_bound", "not_overdetermined"}
    assert f"step_length.R {LARGE_ERROR_PCT + 5:.0f} %" in ws["large_errors"] and "speed 56 %" in ws["large_errors"]
    assert "L 3" not in ws["large_errors"]
    assert "fy.R 0.00" in ws["poor_curve_fit"] and "fx.R" not in ws["poor_curve_fit"]
    assert ws["at_bound"].index("td_angle.L") < ws["at_bound"].index("k.R")   # angles first


def test_unsolved_fits_have_no_quality_warnings():
    assert quality_warnings({"status": "failed", "errors_pct": {"x": 99.0}}) == []


def test_a_stored_solution_that_cannot_be_simulated_says_so():
    doc = _doc()
    doc["apex"] = {**doc["apex"], "y": 1.5}      # flies: no touchdown
    assert "not_resimulated" in codes(quality_warnings(doc))


def test_fit_results_carry_the_warnings(tmp_path):
    """A fit's JSON has quality_warnings (judged on its own outputs) and input_warnings."""
    from _fit_synth import synthetic_subject  # registered by conftest.py

    tan = {"model": {"cop": "tan", "symmetric": True, "legs": ["R", "L"]},
           "params": {"k": 20.0, "td_angle": 0.35, "d": 0.15, "n_gamma": 3.0}, "apex_speed": 0.35}
    subj, _ = synthetic_subject(tan, sid="q", noise=0.0, seed=1, mass=25.0)  # unusual, not wrong
    res = slipfit.fit(dict(subj, model={"cop": "tan", "symmetric": True},
                           params={"k": 18.0, "td_angle": 0.33, "d": 0.15, "n_gamma": 3.0}),
                      free=["k", "td_angle", "apex_speed"], starts=1, identifiability=False)
    assert res["status"] == "solved"
    assert codes(res["input_warnings"]) == ["body_mass_unusual"]
    assert res["quality_warnings"] == quality_warnings(res, resimulate(res))
