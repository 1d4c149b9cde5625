"""The chunked Runge-Kutta phase integrator (models/integrate.py) against scipy's adaptive DOP853
on a right-hand side written here from SPEC section 2, and its event location."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from slipfit.models.integrate import EventSpec, PhaseIntegrator, SimulationFailure, rk_functions
from slipfit.models.laws import COP_LAWS, stance_constants

K, TH = 20.0, 0.35


def _rhs(p):
    def f(t, z):
        x, y, vx, vy = z
        l = math.hypot(x - p, y)
        F = K * (1 - l)
        return [vx, vy, F * (x - p) / l, F * y / l - 1]
    return f


def test_single_support_to_touchdown_matches_scipy():
    law = COP_LAWS["fixed"]
    c = stance_constants(law, 0.0, TH, {"k": K, "k_nl": 0.0})
    x0 = np.array([0.0, 0.97, 0.35, 0.0])
    integ = PhaseIntegrator("fixed", 1, "angle", True, c, math.cos(TH), 1e-11, 1e-12, 1e-13, "test")
    res = integ.run(x0, np.zeros(0), 0.0, 10.0, 0.01, [EventSpec(0, True, -1)])
    assert res.status == 1 and res.t_events[0].size == 1

    def td(t, z):
        return z[1] - math.cos(TH)
    td.terminal, td.direction = True, -1
    ref = solve_ivp(_rhs(0.0), (0, 10), x0, method="DOP853", rtol=1e-12, atol=1e-13, events=td)
    assert res.t_events[0][0] == pytest.approx(ref.t_events[0][0], abs=1e-9)
    assert res.y_events[0][0] == pytest.approx(ref.y_events[0][0], abs=1e-9)
    # the touchdown height is met to round-off by the refined root
    assert res.y_events[0][0][1] == pytest.approx(math.cos(TH), abs=1e-13)


def test_algebraic_cop_stays_on_its_law_and_the_singularity_is_reported():
    law = COP_LAWS["omega2"]
    lp = {"k": K, "k_nl": 0.0, "mu": 0.15}
    p_td = 0.05 - math.sin(TH)  # a leg that touched down at TD angle TH, COM at x = 0.05
    c = stance_constants(law, p_td, TH, lp)
    x0 = np.array([0.05, math.cos(TH), 0.35, -0.1])
    integ = PhaseIntegrator("omega2", 1, None, True, c, 0.0, 1e-11, 1e-12, 1e-13, "test")
    res = integ.run(x0, np.array([p_td]), 0.0, 0.3, 0.01, [EventSpec(2, True, -1)])
    assert res.status == 0  # reached the time bound
    theta = np.arctan2(res.y[0] - res.z[0], res.y[1])
    resid = (res.z[0] - p_td) - 0.15 * (theta + TH)
    assert np.max(np.abs(resid)) < 1e-12
    # mu below -l^2 / y makes 1 + mu y / l^2 <= 0: a named failure, not a silent solution
    bad = stance_constants(law, p_td, TH, {**lp, "mu": -1.5})
    integ = PhaseIntegrator("omega2", 1, None, True, bad, 0.0, 1e-11, 1e-12, 1e-13, "at the test")
    with pytest.raises(SimulationFailure, match="omega2 singularity 1 \\+ mu y / l\\^2|Newton failed on the algebraic COP law at the test"):
        integ.run(x0, np.array([p_td]), 0.0, 0.3, 0.01, [EventSpec(2, True, -1)])


def test_touchdown_event_from_the_touchdown_law():
    with pytest.raises(ValueError, match="unknown touchdown law"):
        rk_functions("fixed", 1, "no_such_law")
    f = rk_functions("fixed", 1, "vbla", True)
    assert f.ne == 4 and f.nd == 4 and f.na == 0
