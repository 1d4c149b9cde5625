"""The output registry (models/outputs.py): derived tables, units from the unit system, the
smooth extrema of sampled outputs, and registration errors."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from slipfit.models.outputs import (NLP_SAMPLED, OUTPUT_KINDS, OUTPUTS, SI_ONLY_OUTPUTS, Keying,
                                    OutputSpec, nlp_outputs, output_unit, register_output,
                                    smooth_max, smooth_min, thesis_targets)
from slipfit.models.units import SI_UNITS


def test_tables_are_derived_from_the_records():
    assert set(OUTPUT_KINDS) | set(SI_ONLY_OUTPUTS) == set(OUTPUTS)
    assert SI_ONLY_OUTPUTS == {"cadence": "steps/min"}
    for name, (kind, per_leg) in OUTPUT_KINDS.items():
        assert OUTPUTS[name].unit_kind == kind and OUTPUTS[name].per_leg == per_leg
        assert output_unit(name, True) == SI_UNITS[kind]
    # the SPEC's keying: steps by their leading leg
    leading = {s.name for s in OUTPUTS.values() if s.keying == Keying.LEADING_LEG}
    assert leading == {"double_support", "step_time", "step_length", "step_frequency",
                       "double_support_pct", "cadence"}
    assert [s.name for s in thesis_targets()] == ["step_length", "single_support", "double_support"]
    assert {s.name for s in nlp_outputs() if s.nlp == NLP_SAMPLED} == {"peak_fy", "com_excursion"}


def test_smooth_extrema_bracket_the_sample_extremes():
    v = [0.3, 1.2, 1.19, -0.5, 1.0]
    x = ca.SX.sym("x", len(v))
    f = ca.Function("f", [x], [smooth_max(ca.vertsplit(x)), smooth_min(ca.vertsplit(x))])
    hi, lo = (float(r) for r in f(v))
    n = len(v)
    assert max(v) <= hi <= max(v) + math.log(n) / 1e4
    assert min(v) - math.log(n) / 1e4 <= lo <= min(v)
    # smooth: finite gradient that sums to 1 (a convex combination of the samples)
    g = ca.Function("g", [x], [ca.gradient(smooth_max(ca.vertsplit(x)), x)])(v)
    assert np.sum(np.array(g)) == pytest.approx(1.0)


def test_register_output_checks_its_record():
    with pytest.raises(ValueError, match="already registered"):
        register_output(OUTPUTS["speed"])
    with pytest.raises(ValueError, match="unknown unit kind"):
        register_output(OutputSpec("x_test", "x", Keying.GAIT, "furlongs", lambda e: 0.0))
    with pytest.raises(ValueError, match="needs a formula"):
        register_output(OutputSpec("x_test", "x", Keying.GAIT, "length"))
    assert "x_test" not in OUTPUTS


def test_outputs_by_name_are_the_full_outputs_and_events_only_need_no_trajectory():
    from slipfit.models.case import parse_case
    from slipfit.models.simulate import simulate
    from slipfit.ocp.cases import geyer_2006_case
    from slipfit.ocp.solve import GaitProblem

    res = GaitProblem(geyer_2006_case()).solve()
    assert res.solved, res.message
    c = parse_case(geyer_2006_case())
    fresh = lambda: simulate(c.config, res.params, res.apex, 2)  # noqa: E731
    g = fresh()
    some = g.outputs(["speed", "energy", "step_time"])
    assert set(some) == {"speed", "energy", "step_time"}
    assert not any(ph.recorded for ph in g.phases)  # event formulas: no samples recorded
    full = fresh().outputs()
    for name, v in some.items():
        assert v == full[name]
    assert fresh().outputs(["peak_fy"])["peak_fy"] == full["peak_fy"]
    with pytest.raises(KeyError, match="cadence"):
        fresh().outputs(["cadence"])  # SI only
