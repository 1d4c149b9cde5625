"""Parameter records (models/paramspec.py) and the law registries' extension points
(models/laws.py): validation that names the field, SI conversion by the unit system, and a law a
user registers at run time that every layer then reads."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest

from slipfit.models import laws
from slipfit.models.laws import COP_LAWS, OMEGA2, register_cop_law, unregister_cop_law
from slipfit.models.paramspec import PARAM_NAMES, PARAM_SPECS, ParamSpec, register_param
from slipfit.models.units import Scale
from slipfit.ocp.solve import GaitProblem


def test_check_names_the_field_and_the_range():
    spec = PARAM_SPECS["mu"]
    spec.check(0.2, "mu.R")
    with pytest.raises(ValueError, match=r"parameter mu.L = -1.0 is outside \(-1.0, inf\)"):
        spec.check(-1.0, "mu.L")
    with pytest.raises(ValueError, match="parameter k.R must be a finite number"):
        PARAM_SPECS["k"].check(math.nan, "k.R")
    with pytest.raises(ValueError, match="unknown unit kind"):
        ParamSpec("x", "furlongs", 0.0, 0.0, 1.0, False, False, (0.0, 1.0), "x")


def test_si_from_the_unit_system():
    sc = Scale(70.0, 0.9)
    g = 9.81
    assert PARAM_SPECS["k"].to_si(20.0, sc) == pytest.approx(20.0 * 70.0 * g / 0.9, rel=1e-14)
    assert PARAM_SPECS["k"].si_unit == "N/m"
    assert PARAM_SPECS["u_td"].to_si(0.1, sc) == pytest.approx(0.1 * math.sqrt(g * 0.9), rel=1e-14)
    assert PARAM_SPECS["mu"].si_unit == "m/rad" and PARAM_SPECS["mu"].to_si(0.2, sc) == pytest.approx(0.18)
    assert PARAM_SPECS["td_angle"].to_si({"R": 0.3}, sc) == {"R": 0.3}


def test_register_param_refuses_a_different_spec_under_a_taken_name():
    with pytest.raises(ValueError, match="already registered"):
        register_param(replace(PARAM_SPECS["k"], default=3.0))
    assert register_param(PARAM_SPECS["k"]) is PARAM_SPECS["k"]


def test_a_user_law_is_read_by_every_layer():
    """omega2 under another name and parameter: the registry makes it a full law (Params, the
    simulator, the NLP), and its gait is omega2's."""
    mu2 = replace(PARAM_SPECS["mu"], name="mu_user")
    law = replace(OMEGA2, name="omega2_user", params=(mu2,), stance_params=("mu_user",),
                  residual=lambda s: laws.omega2_residual(s.x, s.y, s.p, s.const["p_td"],
                                                         s.const["theta_td"], s.const["mu_user"]),
                  progress=lambda th, c: c["mu_user"] * (th + c["theta_td"]),
                  regularity="1 + mu_user y / l^2",
                  path_constraints=(laws.PathConstraint(
                      "DAE regular", lambda s: 1 + s.const["mu_user"] * s.y / s.length**2,
                      0.05, math.inf),),
                  easy_values={"mu_user": 0.0}, template_values={"mu_user": 0.0},
                  example_values={"mu_user": 0.15}, walking_box={}, fit_start={}, plausible={})
    with pytest.raises(ValueError, match="not its params"):
        replace(law, easy_values={"mu": 0.0})
    register_cop_law(law)
    try:
        assert "mu_user" in PARAM_NAMES and "omega2_user" in COP_LAWS
        with pytest.raises(ValueError, match="already registered"):
            register_cop_law(law)
        base = {"symmetric": True}
        r_user = GaitProblem({"model": {**base, "cop": "omega2_user"},
                              "params": {"k": 25.5, "td_angle": 0.35, "mu_user": 0.2},
                              "apex_speed": 0.30}).solve()
        r_ref = GaitProblem({"model": {**base, "cop": "omega2"},
                             "params": {"k": 25.5, "td_angle": 0.35, "mu": 0.2},
                             "apex_speed": 0.30}).solve()
        assert r_user.solved and r_ref.solved, (r_user.message, r_ref.message)
        assert r_user.apex.y == pytest.approx(r_ref.apex.y, abs=1e-9)
        out_u, out_r = r_user.gait.outputs(), r_ref.gait.outputs()
        assert out_u["cop_displacement"]["R"] == pytest.approx(out_r["cop_displacement"]["R"], abs=1e-9)
    finally:
        unregister_cop_law("omega2_user")
    assert "mu_user" not in PARAM_NAMES and "omega2_user" not in COP_LAWS
    # the NLP built for omega2 while mu_user was registered declared it; it must not serve the
    # same omega2 case now (it asked the case for mu_user: KeyError)
    again = GaitProblem({"model": {**base, "cop": "omega2"},
                         "params": {"k": 25.5, "td_angle": 0.35, "mu": 0.2},
                         "apex_speed": 0.30}).solve()
    assert again.solved and again.apex.y == pytest.approx(r_ref.apex.y, abs=1e-9), again.message
    with pytest.raises(ValueError, match="is not a COP law; choose one of"):
        laws.cop_law("omega2_user")
