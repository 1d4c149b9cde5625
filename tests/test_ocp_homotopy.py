"""Homotopy (ocp/homotopy.py): the easy values come from the law records, the blend keeps a
law's data, and a hard tan gait is reached from an easy one and verified."""
from __future__ import annotations

import pytest

from slipfit.models.laws import COP_LAWS, COP_PROFILE
from slipfit.models.params import ModelConfig, Params
from slipfit.ocp import cases
from slipfit.ocp.homotopy import blend, easy_values, homotopy_solve
from slipfit.ocp.solve import GaitProblem


def test_easy_values_from_the_records():
    for name, law in COP_LAWS.items():
        assert easy_values(ModelConfig(cop=name)) == dict(law.easy_values)
    assert easy_values(ModelConfig(cop="tan")) == {"n_gamma": 4.0}


def test_blend_is_linear_and_keeps_data():
    legs = ("R", "L")
    prof = COP_PROFILE.example({"td_angle": 0.35})
    a = Params.from_dict({"k": 10.0, "cop_profile": prof}, legs)
    b = Params.from_dict({"k": {"R": 20.0, "L": 30.0}, "cop_profile": prof}, legs)
    m = blend(a, b, 0.25)
    assert m.values["k"] == {"R": 12.5, "L": 15.0}
    assert m.data == b.data and m.leg_data("cop_profile", "L") == b.leg_data("cop_profile", "L")
    assert blend(a, b, 1.0).values == b.values


def test_homotopy_reaches_a_steep_tan_gait():
    prob = GaitProblem(cases.tan_case(2.1))
    res = homotopy_solve(prob, prob.case.params, prob.case.gait_value)
    assert res is not None and res.solved, res
    assert any("homotopy from {'n_gamma'" in n for n in res.notes)
    assert res.params.get("n_gamma", "R") == pytest.approx(2.1)
    assert res.gait.periodicity_residual() < 1e-6   # verified by re-simulation like every solve
    # nothing to continue from when the values are already the easy ones
    easy = GaitProblem(cases.tan_case(4.0))
    assert homotopy_solve(easy, easy.case.params, easy.case.gait_value) is None
