"""Initial guesses (ocp/simguess.py, ocp/guess.py): sampled from a simulated gait, the NLP's
constraints are met up to the discretisation error when the gait is periodic, and far from it
when it is not; the apex-height scan finds a start that walks."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from slipfit.models.case import ApexState
from slipfit.models.dynamics import apex_energy
from slipfit.models.simulate import simulate
from slipfit.ocp import cases
from slipfit.ocp.guess import initial_point
from slipfit.ocp.simguess import find_walking_start, guess_from_gait, start_apex
from slipfit.ocp.solve import GaitProblem


def _max_violation(nlp, x, p):
    g = np.array(ca.Function("g", [nlp.x, nlp.p], [nlp.g])(x, p)).ravel()
    return float(np.max(np.maximum(nlp.lbg - g, 0) + np.maximum(g - nlp.ubg, 0)))


@pytest.mark.parametrize("name", ["omega1", "omega2", "vbla"])
def test_a_periodic_gait_sampled_onto_the_mesh_nearly_meets_the_constraints(name):
    prob = GaitProblem(cases.ALL_CASES[name]())
    res = prob.solve()
    assert res.solved
    nlp = res.nlp
    p = nlp.parameter_vector(res.params, prob.case.gait_value)
    x_per = initial_point(nlp, guess_from_gait(res.gait, nlp.plan), res.params)
    # the same gait from an apex off the periodic one: far from the periodicity constraints
    a = res.apex
    off = simulate(res.case.config, res.params, ApexState(a.leg, a.dx, a.y - 0.01, a.vx, a.cop_progress,
                                                          a.cop_speed, a.theta_td), 2)
    x_off = initial_point(nlp, guess_from_gait(off, nlp.plan), res.params)
    v_per, v_off = _max_violation(nlp, x_per, p), _max_violation(nlp, x_off, p)
    assert v_per < 1e-3 and v_off > 5 * v_per, (v_per, v_off)
    # the sampled states are the gait's: the guess's apex is the simulation's
    assert x_per[nlp.layout.apex_y] == pytest.approx(res.gait.apexes[0].y)


def test_start_apex_from_energy_and_the_law_states():
    case = GaitProblem(cases.omega1_case()).case
    k = case.params.get("k", "R")
    a = start_apex(case.config, case.params, "R", 0.97, energy=1.03)
    assert apex_energy(0.0, 0.97, a.vx, k, 0.0) == pytest.approx(1.03, abs=1e-12)
    assert (a.cop_progress, a.cop_speed) == (0.0, case.params.get("u_td", "R"))  # omega1 at TD
    assert start_apex(case.config, case.params, "R", 0.97, energy=0.5) is None  # below the potential


def test_walking_start_scan_reports_what_it_did():
    case = GaitProblem(cases.tan_case()).case
    g, report, source = find_walking_start(case.config, case.params, 1, leg="R", apex_speed=0.35,
                                           energy=None)
    assert source == "scan"
    assert g is not None and g.ok and "apex-height scan" in report
    plan = GaitProblem(cases.asymmetric_omega2_case()).plan
    with pytest.raises(ValueError, match="has no"):
        guess_from_gait(simulate(case.config, case.params, g.apexes[0], 1), plan)
