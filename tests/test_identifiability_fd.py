"""The identifiability Jacobian (implicit function theorem on the fit NLP) against finite
differences of the independent walker tests/_slip_synth.py (scipy only): d(spatio-temporal
outputs)/d(k~, theta_td) of the periodic fixed-pivot gait at a fixed apex speed."""
from __future__ import annotations

import numpy as np
import pytest

import _slip_synth as synth
from _fit_synth import synthetic_subject  # registered by conftest.py
from slipfit.fits.fitting.fit import fit
from slipfit.fits.fitting.identifiability import ift_jacobian

K, TH, VA = 20.0, 0.35, 0.35


def walker_outputs(k: float, th: float, guess) -> tuple[dict, tuple]:
    """Step length, single and double support and walking speed (step length / step time, the
    gait is symmetric) of the walker's periodic gait at apex speed VA."""
    w = synth.Walker(k=k, th_td=th, mu=0.0)
    dx, y, vx = w.periodic(VA, guess=guess)
    s = w.step(0.0, [0.0, y, vx, 0.0], -dx, "R", "L")
    T = s["t_apex"]                      # one step, apex to apex
    ds = s["t_lo"] - s["t_td"]
    step = s["p_b"] - (-dx)
    return {"step_length": step, "single_support": T - ds, "double_support": ds,
            "speed": step / T}, (dx, y)


def test_ift_jacobian_equals_finite_differences_of_the_walker():
    case = {"model": {"cop": "fixed", "symmetric": True, "legs": ["R", "L"]},
            "params": {"k": K, "td_angle": TH}, "apex_speed": VA}
    subj, truth = synthetic_subject(case, targets=("step_length", "single_support", "double_support"),
                                    grf=False)
    subj = dict(subj, model=case["model"], params={"k": 0.9 * K, "td_angle": 0.95 * TH})
    res = fit(subj, free=["k", "td_angle"], apex_speed=VA, starts=1, identifiability=False)
    assert res.solved, res.message
    assert res.params.get("k", "R") == pytest.approx(K, rel=1e-5)
    d = ift_jacobian(res.best, res.objective, res.free_vars)
    keys = res.objective.target_keys
    names = [f.name for f in res.free_vars]
    assert names == ["k", "td_angle"]
    # the walker, by central differences (its own periodic gait re-solved at each point)
    base, guess = walker_outputs(K, TH, (0.0, 0.97))
    J_fd = np.zeros((len(keys), 2))
    for col, (dk, dth) in enumerate(((1e-3 * K, 0.0), (0.0, 1e-4))):
        hi, _ = walker_outputs(K + dk, TH + dth, guess)
        lo, _ = walker_outputs(K - dk, TH - dth, guess)
        step = dk or dth
        for row, (name, leg) in enumerate(keys):
            J_fd[row, col] = (hi[name] - lo[name]) / (2 * step)
    for row, (name, leg) in enumerate(keys):
        assert d["y"][row] == pytest.approx(base[name], rel=1e-5), name
    np.testing.assert_allclose(d["J"], J_fd, rtol=2e-3, atol=1e-5)
