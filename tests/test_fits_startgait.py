"""A fit's first trajectory (fits/fitting/startgait.py): the blend of the continuation, the
template gait's own data as an optimum, and the continuation reaching a noise-free synthetic
subject whose targets the SIMULATOR made (tests/_fit_synth.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from slipfit.fits.fitting.objective import FitObjective, eval_curve
from slipfit.fits.fitting.options import SolveLog
from slipfit.fits.fitting.startgait import (TEMPLATE_VALUES, blend_hook_values, continuation_solve,
                                            gait_hook_values, next_gait_value, template_gait,
                                            template_params)
from slipfit.fits.subjects.subject import Subject
from slipfit.models.params import ModelConfig, Params
from slipfit.ocp.solve import GaitProblem

from _fit_synth import synthetic_subject  # registered by conftest.py

TAN = {"model": {"cop": "tan", "symmetric": True, "legs": ["R", "L"]},
       "params": {"k": 20.0, "td_angle": 0.35, "d": 0.15, "n_gamma": 3.0}, "apex_speed": 0.35}


def test_blend_is_geometric_for_targets_and_linear_for_curves():
    h0 = {"fit:targets": np.array([0.5, 2.0, -1.0]), "fit:coef:R:grf:fy": np.array([0.0, 1.0]),
          "fit:stance:R": [1.0, 3.0]}
    h1 = {"fit:targets": np.array([2.0, 8.0, -4.0]), "fit:coef:R:grf:fy": np.array([2.0, 3.0]),
          "fit:stance:R": [2.0, 5.0]}
    for s, h in ((0.0, h0), (1.0, h1)):
        b = blend_hook_values(h0, h1, s)
        np.testing.assert_allclose(b["fit:targets"], h["fit:targets"])
        np.testing.assert_allclose(b["fit:coef:R:grf:fy"], h["fit:coef:R:grf:fy"])
    mid = blend_hook_values(h0, h1, 0.5)
    np.testing.assert_allclose(mid["fit:targets"], [1.0, 4.0, -2.0])          # geometric means
    np.testing.assert_allclose(mid["fit:coef:R:grf:fy"], [1.0, 2.0])
    assert mid["fit:stance:R"] == [1.5, 5.0]   # the stance-time weight is the subject's throughout


def test_template_params_set_only_the_free_names():
    base = Params.from_dict({"k": 13.0, "td_angle": 0.3, "d": 0.2, "n_gamma": 2.5}, ("R", "L"),
                            symmetric=True)
    tp = template_params(base, ["k", "d", "apex_speed"])
    assert tp.get("k", "L") == TEMPLATE_VALUES["k"] and tp.get("d", "R") == TEMPLATE_VALUES["d"]
    assert tp.get("td_angle", "R") == 0.3 and tp.get("n_gamma", "L") == 2.5


@pytest.fixture(scope="module")
def setting():
    subj_raw, truth = synthetic_subject(TAN)
    subj = Subject.from_dict(subj_raw)
    obj = FitObjective.from_subject(subj)
    config = ModelConfig.from_dict(TAN["model"])
    free = ["k", "td_angle", "d", "apex_speed"]
    case = {"model": TAN["model"], "params": TAN["params"], "apex_speed": 0.35, "free": free,
            "subject": {"mass_kg": subj.mass_kg, "leg_length_m": subj.leg_length_m}}
    problem = GaitProblem(case, objective_hook=obj.hook, hook_key=obj.key,
                          options={"regularisation": 1e-6, "min_intervals": 12})
    tmpl = template_gait(config, template_params(problem.case.params, free), 0.35)
    assert tmpl is not None and tmpl.solved
    return subj, truth, obj, problem, tmpl


def test_the_templates_own_outputs_and_curves_replace_the_data(setting):
    subj, truth, obj, problem, tmpl = setting
    h0 = gait_hook_values(obj, tmpl.gait)
    out = tmpl.gait.outputs()
    for (name, leg), v in zip(obj.target_keys, h0["fit:targets"]):
        want = out[name][leg] if leg is not None else out[name]
        assert v == pytest.approx(want, rel=1e-12)
    for leg, kf in obj.curves:
        g = tmpl.gait.grf(leg)
        t = g["t"].to_numpy()
        col = {"grf:fy": "fy", "grf:fx": "fx"}[kf]
        fit_curve = eval_curve(h0[f"fit:coef:{leg}:{kf}"], t / t[-1])
        assert np.max(np.abs(fit_curve - g[col].to_numpy())) < 0.02 * np.max(np.abs(g["fy"]))


def test_the_continuation_reaches_the_subject_and_logs_each_solve(setting):
    subj, truth, obj, problem, tmpl = setting
    log = SolveLog()
    res, report = continuation_solve(problem, obj, tmpl, log=log)
    assert res is not None and res.solved, report
    assert "target continuation" in report
    assert log.entries and log.entries[0]["solve"] == "template gait as the fit's start"
    # noise-free data of a gait of the same laws: the fit reproduces the simulator's targets
    o = res.gait.outputs_si(subj.scale)
    for name in ("step_length", "single_support", "double_support"):
        for leg in ("R", "L"):
            assert o[name][leg] == pytest.approx(truth["outputs"][name][leg], rel=1e-3), name
    assert next_gait_value(problem, res, 0.1) == pytest.approx(float(res.apex.vx))
    assert math.isfinite(float(res.objective))


class _StubProblem:
    """A problem whose solves return the given statuses in turn (no NLP): what _fast_step does
    with a step that IPOPT did not converge."""

    class options:  # noqa: N801 - the attribute SolveLog reads
        ipopt: dict = {"max_iter": 250}

    def __init__(self, statuses):
        self.statuses = list(statuses)
        self.calls = []

    def solve(self, *args, ipopt=None, **kwargs):
        from types import SimpleNamespace

        self.calls.append(dict(ipopt or {}))
        return SimpleNamespace(status=self.statuses.pop(0), gait=None)

    def converged(self, res):
        return res.status == "solved"


@pytest.mark.parametrize("first", [True, False])
def test_an_unconverged_step_is_tried_once_more_with_the_monotone_barrier_update(first):
    from slipfit.fits.fitting.options import (CONTINUATION_JUMP_IPOPT, CONTINUATION_RETRY_IPOPT,
                                              CONTINUATION_STEP_IPOPT)
    from slipfit.fits.fitting.startgait import _fast_step

    caps = CONTINUATION_JUMP_IPOPT if first else CONTINUATION_STEP_IPOPT
    for statuses, accepted in ((["not_converged", "solved"], True),
                               (["infeasible", "not_converged"], False)):
        problem, log = _StubProblem(statuses), SolveLog()
        res, ok, used = _fast_step(problem, None, None, 0.3, {}, first=first, log=log)
        assert ok is accepted and used == 2 and res.status == statuses[1]
        # the same caps both times; the retry with the monotone update, and recorded as such
        assert problem.calls == [caps, {**caps, **CONTINUATION_RETRY_IPOPT}]
        assert problem.calls[1]["mu_strategy"] == "monotone"
        assert "monotone" in log.entries[1]["solve"] and log.entries[1]["ipopt"]["mu_strategy"] == "monotone"
    # a converged step, and a step that converged to a gait the mesh cannot represent (refined
    # instead), are not re-solved with the other update
    problem = _StubProblem(["solved"])
    assert _fast_step(problem, None, None, 0.3, {}, first=first, log=SolveLog())[1:] == (True, 1)
    assert problem.calls == [caps]
