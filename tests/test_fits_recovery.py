"""Recovery of a model's parameters from subjects made by an INDEPENDENT simulator (issue 12).

The subjects come from ``tests/_indep_walker.py`` (scipy only, written from SPEC 2-6, no code
shared with ``slipfit.models``): step lengths, single/double support, cadence, GRF curves and the
WALKING speed (stride length / stride time) as ``speed_mps``.  The fit frees only the model's
parameters; the apex speed is an NLP variable (never fixed at the walking speed, which differs
from it by 5-8 % in these gaits) and the walking speed is data.  Noise-free, the fit must return
the truth within 0.5 % (the residual is the GRF basis' representation error, ~1e-4 relative).
"""
from __future__ import annotations

import math

import pytest

from slipfit.fits.fitting.fit import fit

from _indep_walker import Leg, subject  # registered by conftest.py

TOL = 0.005  # relative


def _value(res, label: str) -> float:
    name, _, leg = label.partition(".")
    return float(res.params.get(name, leg or res.params.legs[0]))


def _check(res, truth: dict[str, float], walking: float, apex: float, tol: float = TOL) -> None:
    assert res.solved, res.message
    errs = {k: abs(_value(res, k) / v - 1) for k, v in truth.items()}
    assert max(errs.values()) < tol, errs
    d = res.to_dict()
    # the apex speed was an NLP variable and came back at the walker's, not the walking speed
    assert "apex_speed" in d["dof"]["free"]
    ws = d["walking_speed"]
    assert not ws["apex_speed_fixed"]
    assert abs(ws["model_mps"] / walking - 1) < TOL
    assert abs(ws["apex_speed_mps"] / apex - 1) < tol
    assert abs(apex / walking - 1) > 0.02  # the two speeds really differ in this gait


def test_fixed_pivot_vbla_k_rho():
    leg = Leg(k=22.0, cop="fixed", touchdown="vbla", rho=0.3)
    subj, tr = subject({"R": leg, "L": leg}, "R", vx=0.35, guess=(0.0, 0.97))
    subj.update(model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
                params={"k": 16.0, "rho": 0.2})
    res = fit(subj, free=["k", "rho"], starts=1, identifiability=False)
    _check(res, {"k": 22.0, "rho": 0.3}, subj["speed_mps"], tr["apex_speed"] * math.sqrt(9.81))
    assert res.config.walking_speed == "target"


def test_symmetric_tan_k_theta_d():
    leg = Leg(k=20.0, td_angle=0.35, cop="tan", d=0.15, n_gamma=3.0)
    subj, tr = subject({"R": leg, "L": leg}, "R", vx=0.35, guess=(0.0, 0.97))
    subj.update(model={"cop": "tan", "symmetric": True},
                params={"k": 15.0, "td_angle": 0.3, "d": 0.1, "n_gamma": 3.0})
    res = fit(subj, free=["k", "td_angle", "d"], starts=1, identifiability=False)
    _check(res, {"k": 20.0, "td_angle": 0.35, "d": 0.15}, subj["speed_mps"],
           tr["apex_speed"] * math.sqrt(9.81))


def test_asymmetric_omega2_k_theta_per_leg():
    """k~ and theta_td per leg (mu given), from the spatio-temporal data and the walking speed
    (a target, the default), one start: within the issue's 0.5 % since the fit polishes its best
    start from its own solution with fresh IPOPT multipliers
    (slipfit.fits.fitting.multistart.polish_best; before, the template continuation's last solve
    stopped with IPOPT's success 1 % off, objective 2.4e-4, and this test allowed 3 %).

    NOT YET with the walker's GRF curves added: 1.8 % off (walking speed as an equality) or 6 %
    (a target: the careful continuation stalls) from 1 or 4 starts; left open in issue 12."""
    mp = Leg(k=24.0, td_angle=0.33, cop="omega2", mu=0.15)
    lp = Leg(k=25.5, td_angle=0.35, cop="omega2", mu=0.20)
    subj, tr = subject({"MP": mp, "LP": lp}, "MP", vx=0.30, guess=(0.0, 0.96, 24.0),
                       free_param=("MP", "k"), grf=False)  # k.MP solved: periodic at apex 0.30
    subj.update(model={"cop": "omega2", "symmetric": False},
                params={"k": {"MP": 22.0, "LP": 28.0}, "td_angle": {"MP": 0.31, "LP": 0.38},
                        "mu": {"MP": 0.15, "LP": 0.20}})
    truth = {"k.MP": mp.k, "k.LP": 25.5, "td_angle.MP": 0.33, "td_angle.LP": 0.35}
    res = fit(subj, free=list(truth), starts=1, identifiability=False)
    _check(res, truth, subj["speed_mps"], tr["apex_speed"] * math.sqrt(9.81))
    assert abs(truth["k.MP"] - truth["k.LP"]) > 1.0  # the legs differ, and the fit tells them apart
    assert abs(_value(res, "k.MP") - _value(res, "k.LP")) > 1.0
    # the periodicity fixes the apex speed of an asymmetric moving-COP gait
    assert res.dof["fixed_by_periodicity"] == ["apex_speed"]


def test_apex_speed_fixed_only_when_the_user_fixes_it():
    """``apex_speed`` given and not free: fixed (and said so); otherwise an NLP variable, never
    the walking speed."""
    from slipfit.fits.fitting.options import resolve_config
    from slipfit.fits.subjects.subject import Subject

    leg = Leg(k=22.0, cop="fixed", touchdown="vbla", rho=0.3)
    subj, _ = subject({"R": leg, "L": leg}, "R", vx=0.35, guess=(0.0, 0.97), grf=False)
    subj.update(model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
                params={"k": 16.0, "rho": 0.2})
    s = Subject.from_dict(subj)
    cfg = resolve_config(s, {"free": ["k", "rho"]})
    assert "apex_speed" in cfg.free and not cfg.apex_speed_fixed
    cfg = resolve_config(s, {"free": ["k", "rho"], "apex_speed": 0.35})
    assert "apex_speed" not in cfg.free and cfg.apex_speed_fixed and cfg.apex_speed == 0.35
    cfg = resolve_config(s, {"free": ["k", "rho", "apex_speed"], "apex_speed": 0.35})
    assert "apex_speed" in cfg.free and not cfg.apex_speed_fixed
