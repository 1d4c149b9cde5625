"""A fit's result (fits/fitting/result.py): parameters in SI by the models layer's unit system,
errors as defined in SPEC section 7 from the result's own SI outputs, and a strict-JSON
RESULT."""
from __future__ import annotations

import json
import math

import pytest

from slipfit.fits.fitting.fit import fit
from slipfit.fits.fitting.result import PARAM_SI
from slipfit.models.jsonio import jsonable
from slipfit.models.params import PARAM_SPECS
from slipfit.models.units import Scale

from _fit_synth import synthetic_subject  # registered by conftest.py

TAN = {"model": {"cop": "tan", "symmetric": True, "legs": ["R", "L"]},
       "params": {"k": 20.0, "td_angle": 0.35, "d": 0.15, "n_gamma": 3.0}, "apex_speed": 0.35}
KIND = {"k": "stiffness", "k_nl": "stiffness_nl", "d": "length", "mu": "length", "u_td": "speed"}


def test_param_si_conversions_follow_the_unit_system():
    sc = Scale(63.0, 0.93)
    assert set(PARAM_SI) == set(PARAM_SPECS)
    for name, (unit, conv) in PARAM_SI.items():
        want = 1.7 * sc.factor(KIND[name]) if name in KIND else 1.7
        assert conv(1.7, sc) == pytest.approx(want, rel=1e-12), name
        assert unit


@pytest.fixture(scope="module")
def result():
    subj, truth = synthetic_subject(TAN, mass=63.0, leg=0.93)
    # step lengths 5 % longer than the simulated gait's: a fit that is not exact at once
    subj["targets"]["step_length"] = {k: 1.05 * v for k, v in subj["targets"]["step_length"].items()}
    res = fit(subj, model=TAN["model"], free=["k", "td_angle", "d", "apex_speed"], starts=1)
    assert res.solved, res.message
    return res


def test_params_si_and_errors_from_the_results_own_values(result):
    res = result
    sc = Scale(63.0, 0.93)
    si = res.params_si()
    k = res.params.get("k", "R")
    assert si["k"]["R"] == pytest.approx(k * 63.0 * 9.81 / 0.93, rel=1e-12) and si["k"]["unit"] == "N/m"
    assert si["apex_speed"]["value"] == pytest.approx(res.best.apex.vx * math.sqrt(9.81 * 0.93))
    o = res.gait.outputs_si(sc)
    rows = {(r["output"], r["leg"]): r for r in res.errors_table()}
    for name, data in res.subject.targets.items():
        for leg, d in data.items():
            r = rows[name, leg]
            assert r["data"] == d and r["model"] == pytest.approx(o[name][leg])
            assert r["error_pct"] == pytest.approx(100 * (o[name][leg] - d) / d, rel=1e-9)
            assert res.errors()[name][leg] == pytest.approx(abs(r["error_pct"]), rel=1e-9)


def test_the_result_is_strict_json_and_names_its_configuration(result):
    d = json.loads(json.dumps(jsonable(result.to_dict()), allow_nan=False))
    assert d["status"] == "solved" and d["subject_id"] == result.subject.id
    assert d["config"]["free"] == ["k", "td_angle", "d", "apex_speed"]
    assert set(d["config"]["ipopt_layers"]) == {"fit", "continuation_jump", "continuation_step",
                                                "careful", "seeded_start", "own_start"}
    assert d["fit_solver"]["n_starts"] == 1 and d["starts"][0]["solves"]
    assert d["params_si"]["d"]["R"] == pytest.approx(d["params"]["d"]["R"] * 0.93
                                                     if isinstance(d["params"]["d"], dict)
                                                     else d["params"]["d"] * 0.93)
