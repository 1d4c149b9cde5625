"""Confidence intervals of a fit (issue #14; slipfit.fits.fitting.uncertainty).

Checked against what the intervals claim, on subjects of the INDEPENDENT walker
(tests/_indep_walker.py) with 2 % noise on every datum (tests/_coverage.py): the 90 % intervals
hold the truth in 80-97 % of 40 noisy replicates, and the standard errors they come from match
the spread of the 40 refitted estimates.  The full study of the three laws (fixed pivot + VBLA,
tan, omega2) is ``python tests/_coverage.py`` (numbers in the issue note); here the fixed-pivot
VBLA law, whose fits take ~0.5 s, runs all 40 replicates.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from slipfit.fits.fitting.fit import fit
from slipfit.fits.fitting.uncertainty import UncertaintyOptions

from _coverage import clean_subject, coverage
from _indep_walker import Leg, subject


@pytest.fixture(scope="module")
def vbla_study():
    return coverage("fixed+vbla", n=40, rel_sd=0.02, seed=3)


def test_90pct_intervals_cover_the_truth_in_80_to_97pct_of_40_replicates(vbla_study):
    r = vbla_study
    assert r["solved"] == 40
    assert 0.80 <= r["pooled"] <= 0.97, r["coverage"]
    for k, c in r["coverage"].items():
        assert c >= 0.75, (k, r["coverage"])


def test_standard_errors_match_the_spread_of_the_refitted_estimates(vbla_study):
    """The sandwich SE of each parameter and of the walking speed (delta method) against the
    SD of the 40 estimates of independent noisy replicates: equal within the sampling error of
    an SD from 40 draws (~11 %), bounded here at a factor 1.35."""
    r = vbla_study
    for k, values in r["estimates"].items():
        ratio = r["median_se"][k] / float(np.std(values, ddof=1))
        assert 1 / 1.35 < ratio < 1.35, (k, ratio)
    v, s = np.array(r["speed"]).T
    ratio = float(np.median(s)) / float(np.std(v, ddof=1))
    assert 1 / 1.35 < ratio < 1.35, ratio


def _vbla_subject(**spread_pct):
    leg = Leg(k=22.0, cop="fixed", touchdown="vbla", rho=0.3)
    subj, _ = subject({"R": leg, "L": leg}, "R", vx=0.35, guess=(0.0, 0.97), grf=False)
    subj.update(model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
                params={"k": 16.0, "rho": 0.2})
    if spread_pct:
        subj["spread"] = {n: ({l: abs(v) * spread_pct["pct"] / 100 for l, v in t.items()}
                              if isinstance(t, dict) else abs(t) * spread_pct["pct"] / 100)
                          for n, t in subj["targets"].items()}
        subj["spread"]["speed"] = subj["speed_mps"] * spread_pct["pct"] / 100
    return subj


def test_noise_source_named_and_intervals_scale_with_the_spread():
    """No stated noise, no spread, and as many data as unknowns: no intervals, and the reason
    says what to give.  The subject's spread (stride-to-stride SD) is used when given, and the
    intervals grow in proportion to it (the sandwich is linear in the data's SD)."""
    res = fit(_vbla_subject(), free=["k", "rho"], starts=1, identifiability=False, stability="off")
    assert res.solved
    u = res.uncertainty
    assert u["available"] is False and "noise_pct" in u["reason"]
    se = {}
    for pct in (2.0, 4.0):
        res = fit(_vbla_subject(pct=pct), free=["k", "rho"], starts=1, identifiability=False,
                  stability="off")
        u = res.uncertainty
        assert u["available"] and "spread" in u["noise"]
        se[pct] = {k: v["se"] for k, v in u["params"].items()}
    for k in se[2.0]:
        assert se[4.0][k] / se[2.0][k] == pytest.approx(2.0, rel=0.02)
    stated = fit(_vbla_subject(), free=["k", "rho"], starts=1, identifiability=False,
                 stability="off", uncertainty={"noise_pct": 2.0}).uncertainty
    assert stated["noise"].startswith("stated")
    for k in se[2.0]:
        assert stated["params"][k]["se"] == pytest.approx(se[2.0][k], rel=0.02)


def test_stiffness_ratio_interval_tells_different_legs_apart_and_equal_ones_not():
    """Asymmetric omega2 fits of two independent-walker gaits (2 % stated noise): legs of k~
    25.5 and ~22.4 (ratio ~0.88) give a k.MP / k.LP interval that excludes 1; two identical
    legs give one that holds 1."""
    subj, truth = clean_subject("omega2")
    res = fit(subj, free=list(truth), starts=1, identifiability=False, stability="off",
              uncertainty={"noise_pct": 2.0})
    r = res.uncertainty["ratios"]["k.MP/k.LP"]
    true_ratio = truth["k.MP"] / truth["k.LP"]
    assert r["lower"] <= true_ratio <= r["upper"] and r["excludes_1"], r
    same = Leg(k=24.0, td_angle=0.34, cop="omega2", mu=0.15)
    twin = copy.deepcopy(same)
    s2, _ = subject({"MP": same, "LP": twin}, "MP", vx=0.30, guess=(0.0, 0.96, 0.30),
                    targets=("step_length", "single_support", "double_support", "cadence"),
                    grf=False, free_param=None)
    s2.update(model={"cop": "omega2", "symmetric": False},
              params={"k": {"MP": 22.0, "LP": 26.0}, "td_angle": {"MP": 0.32, "LP": 0.36},
                      "mu": {"MP": 0.15, "LP": 0.15}})
    res2 = fit(s2, free=["k.MP", "k.LP", "td_angle.MP", "td_angle.LP"], starts=1,
               identifiability=False, stability="off", uncertainty={"noise_pct": 2.0})
    assert res2.solved, res2.message
    r2 = res2.uncertainty["ratios"]["k.MP/k.LP"]
    assert r2["lower"] <= 1.0 <= r2["upper"] and not r2["excludes_1"], r2


@pytest.mark.parametrize("value, field", [({"level": 1.5}, "uncertainty.level"),
                                          ({"method": "bootstrap"}, "uncertainty.method"),
                                          ({"noise_pct": -1}, "uncertainty.noise_pct"),
                                          ({"noise": 2}, "unknown field"), ("yes", "uncertainty")])
def test_bad_uncertainty_options_name_the_field(value, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        UncertaintyOptions.from_option(value)
    subj = _vbla_subject()
    with pytest.raises(ValueError, match="uncertainty"):
        fit(subj, free=["k", "rho"], starts=1, uncertainty=value)


def test_profile_intervals_rise_as_the_linearisation_predicts():
    """``method: "profile"``: each interval end is a RE-SOLVED fit with that quantity held
    fixed, where the objective rose by q^2 V_jj / (H^-1)_jj.  At 2 % noise the Gauss-Newton ends
    already give that rise within 15 % (an independent check of the IFT covariance against
    re-solved gaits); at 10 % the profile ends are found where the rise meets it within the
    module's tolerance, and they lie on either side of the estimate."""
    from slipfit.fits.fitting.profile import PROFILE_RTOL

    rng = np.random.default_rng(5)
    from _coverage import noisy
    subj = noisy(_vbla_subject(), 0.02, rng)
    for noise, tol in ((2.0, 0.15), (10.0, PROFILE_RTOL)):
        res = fit(subj, free=["k", "rho"], starts=1, identifiability=False, stability="off",
                  uncertainty={"noise_pct": noise, "method": "profile"})
        pr = res.uncertainty["profile"]
        assert pr["available"]
        for lab, rec in pr["params"].items():
            assert rec["lower"] < rec["value"] < rec["upper"], (lab, rec)
            for side in ("lower", "upper"):
                assert rec[f"rise_{side}"] == pytest.approx(rec["target_rise"], rel=tol), (noise, lab, rec)
            if noise == 2.0:
                gn = res.uncertainty["params"][lab]
                assert rec["lower"] == pytest.approx(gn["lower"], rel=1e-3)
