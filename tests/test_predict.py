"""``slipfit.predict`` / ``slipfit predict`` (issue #14, prediction): a fitted subject walking at
another WALKING speed (stride length / stride time), checked against the INDEPENDENT scipy walker
(tests/_indep_walker.py, no slipfit code): the gait the walker walks with the same legs at that
speed is the prediction's, to well within 1 %.
"""
from __future__ import annotations

import copy
import json
import math
import subprocess
import sys

import pytest
from scipy.optimize import brentq

import slipfit
from slipfit.fits.fitting.fit import fit
from slipfit.fits.fitting.predict import predict
from slipfit.models.jsonio import jsonable

from _indep_walker import Leg, Walker, subject  # registered by conftest.py

G = 9.81
TOL = 0.01                       # the prompt's bound; the measured errors are ~1e-4
SUPPORT = ("stance_time", "double_support", "step_length")
VBLA = Leg(k=22.0, cop="fixed", touchdown="vbla", rho=0.3)


def _si(o: dict, name: str, leg: str, l0: float = 1.0) -> float:
    """An independent-walker output (non-dimensional) in SI."""
    return o[name][leg] * (l0 if name == "step_length" else math.sqrt(l0 / G))


@pytest.fixture(scope="module")
def vbla_fit():
    """A fixed-pivot VBLA subject (k~ 22, rho 0.3) at apex speed 0.35, fitted (free k, rho)."""
    subj, tr = subject({"R": VBLA, "L": VBLA}, "R", vx=0.35, guess=(0.0, 0.97))
    subj.update(model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
                params={"k": 16.0, "rho": 0.2})
    res = fit(subj, free=["k", "rho"], starts=1, identifiability=False, stability="off")
    assert res.solved, res.message
    return res


@pytest.fixture(scope="module")
def vbla_fit_dict(vbla_fit):
    return json.loads(json.dumps(jsonable(vbla_fit.to_dict())))


@pytest.fixture(scope="module")
def second_gait():
    """The walker's gait with the same legs at apex speed 0.30 (walking ~11 % slower)."""
    return subject({"R": VBLA, "L": VBLA}, "R", vx=0.30, guess=(0.0, 0.975))


def test_vbla_predicts_the_walkers_gait_at_another_speed(vbla_fit, second_gait):
    subj2, tr2 = second_gait
    V = subj2["speed_mps"]
    r = predict(vbla_fit, walking_speed=V)          # a FitResult is accepted
    assert r["status"] == "solved", r["message"]
    for name in SUPPORT:
        for leg in ("R", "L"):
            assert r["outputs_si"][name][leg] == pytest.approx(_si(tr2["outputs"], name, leg), rel=TOL)
    # the walking speed is V; the apex speed the NLP found is the walker's (which differs from it)
    assert r["outputs_si"]["speed"] == pytest.approx(V, rel=1e-6)
    assert r["apex"]["vx"] == pytest.approx(0.30, rel=1e-3)
    assert abs(r["outputs_si"]["apex_speed"] / V - 1) > 0.02
    p = r["prediction"]
    assert p["walking_speed_mps"] == V and p["speed_reached_mps"] == pytest.approx(V, rel=1e-6)
    assert p["decided_by_speed"] == ["apex_speed"] and p["touchdown"].startswith("vbla: rho kept")
    assert {"k", "rho"} <= set(p["kept"])
    for name in ("k", "rho"):                        # the fitted parameters, kept
        assert r["params"][name] == pytest.approx(vbla_fit.params.get(name, "R"), rel=1e-12)
    # the fit's own intervals (its uncertainty record) propagated: each holds the prediction
    iv = r["intervals_si"]
    for name in SUPPORT:
        for leg in ("R", "L"):
            lo, hi = iv[name][leg]
            assert lo <= r["outputs_si"][name][leg] <= hi, (name, leg, lo, hi)
    # a fit without an uncertainty record: no intervals, and the result says why
    d = vbla_fit.to_dict()
    d["uncertainty"] = None
    r2 = predict(json.loads(json.dumps(jsonable(d))), walking_speed=V)
    assert r2["intervals_si"] is None and "no uncertainty" in r2["intervals"]["reason"]


def test_at_the_fits_own_speed_the_fitted_gait(vbla_fit_dict):
    V = vbla_fit_dict["outputs_si"]["speed"]
    r = predict(vbla_fit_dict, walking_speed=V, intervals=False)
    assert r["status"] == "solved", r["message"]
    for name in SUPPORT + ("single_support", "peak_fy"):
        for leg in ("R", "L"):
            assert r["outputs_si"][name][leg] == pytest.approx(vbla_fit_dict["outputs_si"][name][leg],
                                                               rel=1e-6)
    assert r["apex"]["vx"] == pytest.approx(vbla_fit_dict["apex"]["vx"], rel=1e-6)


def _walker_at_speed(k: float, rho: float, V_nd: float, vx0: float) -> dict:
    """The independent walker's outputs with legs (k, rho) at walking speed V_nd (non-dim),
    the apex speed found by root finding near vx0."""
    leg = Leg(k=k, cop="fixed", touchdown="vbla", rho=rho)
    w = Walker({"R": leg, "L": leg})

    def outputs(vx):
        ap = w.periodic("R", vx=vx, guess=(0.0, 0.975))
        return w.outputs(ap, n_grf=2)

    vx = brentq(lambda v: outputs(v)["speed"] - V_nd, vx0 - 0.01, vx0 + 0.01, xtol=1e-12)
    return outputs(vx)


def test_intervals_by_the_delta_method_against_the_walker(vbla_fit_dict):
    """A hand-made covariance of k (and an apex-speed entry the prediction leaves out): the
    stance-time SD is |d stance / d k| x SD(k), the slope taken from the independent walker at
    the same walking speed."""
    fit_d = copy.deepcopy(vbla_fit_dict)
    sd_k = 0.5
    fit_d["uncertainty"] = {"level": 0.9, "labels": ["apex_speed", "k"],
                            "covariance": [[1e-4, 0.0], [0.0, sd_k ** 2]]}
    V = 1.10
    r = predict(fit_d, walking_speed=V)
    assert r["status"] == "solved", r["message"]
    iv = r["intervals"]
    assert iv["available"] and iv["labels"] == ["k"]
    assert [x["label"] for x in iv["left_out"]] == ["apex_speed"]
    z = 1.6448536269514722                          # the normal quantile of 90 %
    k, rho = fit_d["params"]["k"], fit_d["params"]["rho"]
    V_nd, vx0 = V / math.sqrt(G), r["apex"]["vx"]
    h = 0.05
    up, dn = _walker_at_speed(k + h, rho, V_nd, vx0), _walker_at_speed(k - h, rho, V_nd, vx0)
    for name in ("stance_time", "step_length"):
        slope = (_si(up, name, "R") - _si(dn, name, "R")) / (2 * h)
        lo, hi = r["intervals_si"][name]["R"]
        assert (hi - lo) / 2 == pytest.approx(z * abs(slope) * sd_k, rel=0.01)
        assert (lo + hi) / 2 == pytest.approx(r["outputs_si"][name]["R"], rel=1e-12)
    # the walking speed is held by the prediction: no spread
    lo, hi = r["intervals_si"]["speed"]
    assert hi - lo < 1e-6 * V


def test_asymmetric_moving_cop_adapts_the_touchdown_angles():
    """An asymmetric omega2 gait (its periodicity fixes the apex speed): the touchdown angles
    adapt, least change from the fitted ones; the predicted gait is a periodic gait of the
    independent walker with those angles, walking at V."""
    case = {"model": {"cop": "omega2", "legs": ["MP", "LP"], "symmetric": False},
            "params": {"k": {"MP": 24.0, "LP": 25.5}, "td_angle": {"MP": 0.33, "LP": 0.35},
                       "mu": {"MP": 0.15, "LP": 0.20}},
            "apex_speed": 0.30, "free": ["k.MP"], "subject": {"mass_kg": 70.0, "leg_length_m": 0.9}}
    fitd = slipfit.solve(case)                       # a FIT-like RESULT of a solved gait
    assert fitd["status"] == "solved", fitd["message"]
    fitd["subject"] = case["subject"]
    V = 1.04 * fitd["outputs_si"]["speed"]
    r = predict(fitd, walking_speed=V)
    assert r["status"] == "solved", r["message"]
    p = r["prediction"]
    assert p["decided_by_speed"] == ["apex_speed", "td_angle.MP", "td_angle.LP"]
    assert p["touchdown"].startswith("angle: least change of td_angle")
    reached = [t for t in p["tried"] if t["reached"]]
    chosen = [t for t in reached if t["chosen"]]
    assert len(chosen) == 1 and chosen[0]["squared_change"] == min(t["squared_change"] for t in reached)
    for name in ("k", "mu"):
        for leg in ("MP", "LP"):
            assert r["params"][name][leg] == pytest.approx(fitd["params"][name][leg], rel=1e-12)
    td = r["params"]["td_angle"]
    assert all(abs(td[l] - fitd["params"]["td_angle"][l]) > 1e-4 for l in ("MP", "LP"))
    legs = {l: Leg(k=r["params"]["k"][l], td_angle=td[l], cop="omega2", mu=r["params"]["mu"][l])
            for l in ("MP", "LP")}
    w = Walker(legs)
    ap = r["apex"]
    wa = w.periodic(ap["leg"], vx=None, guess=(ap["dx"], ap["y"], ap["vx"]))
    o = w.outputs(wa, n_grf=2)
    l0 = case["subject"]["leg_length_m"]
    assert o["speed"] * math.sqrt(G * l0) == pytest.approx(V, rel=1e-5)
    for name in SUPPORT:
        for leg in ("MP", "LP"):
            assert r["outputs_si"][name][leg] == pytest.approx(_si(o, name, leg, l0), rel=1e-4)


@pytest.fixture
def fixed_angle_fit() -> dict:
    """A solved symmetric fixed-pivot CASE with a fixed touchdown angle (k~ 20, 0.35 rad, apex
    speed 0.35; 80 kg, l0 1 m) as the FIT (it walks 1.16 m/s)."""
    case = {"model": {"cop": "fixed", "touchdown": "angle", "legs": ["R", "L"], "symmetric": True},
            "params": {"k": 20.0, "td_angle": 0.35}, "apex_speed": 0.35,
            "subject": {"mass_kg": 80.0, "leg_length_m": 1.0}}
    fitd = slipfit.solve(case)
    assert fitd["status"] == "solved", fitd["message"]
    fitd["subject"] = case["subject"]
    return fitd


def test_fixed_angle_keeps_the_angles_and_matches_the_walker(fixed_angle_fit):
    """A symmetric fixed-pivot gait with a fixed touchdown angle (a solved CASE as the FIT):
    the apex speed alone reaches the speed, the angle kept; the independent walker with the same
    legs at the apex speed it finds walks the predicted gait."""
    fitd = fixed_angle_fit
    leg = Leg(k=20.0, td_angle=0.35)
    subj2, tr2 = subject({"R": leg, "L": leg}, "R", vx=0.32, guess=(0.0, 0.96), grf=False)
    assert abs(tr2["apex"]["dx"]) < 1e-9 and tr2["speed"] > 0.3  # the walking gait
    r = predict(fitd, walking_speed=subj2["speed_mps"])
    assert r["status"] == "solved", r["message"]
    p = r["prediction"]
    assert p["decided_by_speed"] == ["apex_speed"] and p["touchdown"].startswith("angle: the fitted")
    assert r["params"]["td_angle"] == pytest.approx(0.35, rel=1e-12)
    assert r["apex"]["vx"] == pytest.approx(0.32, rel=1e-4)
    for name in SUPPORT:
        for leg_name in ("R", "L"):
            assert r["outputs_si"][name][leg_name] == pytest.approx(
                _si(tr2["outputs"], name, leg_name), rel=1e-4)


def test_a_speed_beyond_walking_stops_where_the_walking_gaits_end(fixed_angle_fit):
    """Faster than the fitted legs can walk: the prediction is not solved, stops each continuation
    at the end of walking (a single-support force at ~0 BW: the COM about to leave the ground)
    instead of grinding out its solves, and says so.  The independent walker with the same legs
    at the closest gait's apex confirms it: its vertical force in single support is ~0 there, and
    it walks the reported speed."""
    from slipfit.fits.fitting.predict import MAX_SOLVES, WALKING_END_FY_BW

    fitd = fixed_angle_fit
    r = predict(fitd, walking_speed=1.6, intervals=False)        # the fit walks 1.16 m/s
    assert r["status"] != "solved"
    assert "1.6 m/s not reached" in r["message"] and "the walking gaits end" in r["message"]
    tried = r["prediction"]["tried"]
    assert tried and all("the walking gaits end" in t["why"] for t in tried)
    assert all(len(t["continuation"]) < MAX_SOLVES for t in tried)
    a, th = r["apex"], r["params"]["td_angle"]
    th = th["R"] if isinstance(th, dict) else th
    w = Walker({"R": Leg(k=20.0, td_angle=th), "L": Leg(k=20.0, td_angle=th)})
    o = w.outputs({"leg": a["leg"], "dx": a["dx"], "y": a["y"], "vx": a["vx"], "th_td": th})
    assert o["speed"] * math.sqrt(G) == pytest.approx(r["prediction"]["speed_reached_mps"], rel=1e-4)
    for leg, g in o["grf"].items():
        ds, ss = o["double_support"][leg], o["single_support"][leg]
        single = (g["t"] >= ds) & (g["t"] <= ds + ss)
        assert 0.0 <= float(g["fy"][single].min()) < WALKING_END_FY_BW, leg


def test_touchdown_reference_is_checked(vbla_fit_dict):
    with pytest.raises(ValueError, match="touchdown_reference.X: not one of the legs"):
        predict(vbla_fit_dict, walking_speed=1.0, touchdown_reference={"X": 0.3})
    with pytest.raises(ValueError, match="touchdown_reference.R = 'a'"):
        predict(vbla_fit_dict, walking_speed=1.0, touchdown_reference={"R": "a"})


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize("speed, match", [(0.0, "walking_speed = 0.0"), (-1.0, "walking_speed = -1.0"),
                                          (math.nan, "walking_speed = nan"),
                                          ("fast", "walking_speed = 'fast'"),
                                          (True, "walking_speed = True")])
def test_bad_speed_is_one_line(vbla_fit_dict, speed, match):
    with pytest.raises(ValueError, match=match) as exc:
        predict(vbla_fit_dict, walking_speed=speed)
    assert "\n" not in str(exc.value)


def test_bad_fit_names_the_field(vbla_fit_dict):
    bad = dict(vbla_fit_dict, status="not_converged")
    with pytest.raises(ValueError, match="fit.status = 'not_converged'"):
        predict(bad, walking_speed=1.0)
    for field in ("params", "model", "apex"):
        bad = {k: v for k, v in vbla_fit_dict.items() if k != field}
        with pytest.raises(ValueError, match=f"fit.{field} is missing"):
            predict(bad, walking_speed=1.0)
    with pytest.raises(ValueError, match="fit must be a FIT object"):
        predict([1, 2], walking_speed=1.0)
    bad = dict(vbla_fit_dict, uncertainty={"labels": ["k"], "covariance": [[1.0, 0.0]]})
    with pytest.raises(ValueError, match="fit.uncertainty.covariance"):
        predict(bad, walking_speed=vbla_fit_dict["outputs_si"]["speed"])


# ---------------------------------------------------------------------- command line
def _cli(*args):
    return subprocess.run([sys.executable, "-m", "slipfit", "predict", *map(str, args)],
                          capture_output=True, text=True)


def test_cli_predict(tmp_path, vbla_fit_dict, second_gait):
    f = tmp_path / "fit.json"
    f.write_text(json.dumps(vbla_fit_dict))
    out = tmp_path / "r.json"
    V = second_gait[0]["speed_mps"]
    p = _cli(f, "--speed", V, "--out", out)
    assert p.returncode == 0, p.stderr
    r = json.loads(out.read_text())
    for key in ("status", "message", "params", "apex", "events", "outputs", "outputs_si",
                "periodicity_residual", "solver", "prediction"):
        assert key in r
    assert r["status"] == "solved" and r["outputs_si"]["speed"] == pytest.approx(V, rel=1e-6)
    assert "prediction: vbla: rho kept" in p.stdout
    for bad in ("abc", "0"):
        p = _cli(f, "--speed", bad)
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
        assert "--speed" in p.stderr
    u = tmp_path / "unsolved.json"
    u.write_text(json.dumps(dict(vbla_fit_dict, status="not_converged")))
    p = _cli(u, "--speed", V)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert "fit.status = 'not_converged'" in p.stderr
    p = _cli(f, "--speed", V, "--out", tmp_path / "no" / "r.json")
    assert p.returncode == 2 and "does not exist" in p.stderr
