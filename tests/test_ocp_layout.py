"""The typed NLP layout (ocp/layout.py) of a built gait NLP: blocks partition x, parameter keys
partition p, and the typed accessors point at the variables they name."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from slipfit.models.laws import COP_PROFILE
from slipfit.models.params import PARAM_SPECS, ModelConfig, Params
from slipfit.ocp.layout import NLPBuilder, ParamKey
from slipfit.ocp.transcription import GaitNLP


@pytest.fixture(scope="module")
def nlp():
    cfg = ModelConfig(cop="measured", legs=("MP", "LP"), symmetric=False)
    hook = lambda sym: sym.parameter(("test", "w"), 2)[1] * sym.spatiotemporal()["speed"]
    return GaitNLP(cfg, [("k", "MP"), ("td_angle", "LP")], gait_free=True, n_intervals=4,
                   objective_hook=hook)


def test_blocks_partition_x_and_keys_partition_p(nlp):
    lay = nlp.layout
    covered = np.zeros(nlp.x.numel(), int)
    for b in lay.x_blocks:
        covered[b.start:b.stop] += 1
    assert np.all(covered == 1)
    covered = np.zeros(nlp.p.numel(), int)
    for _, s, n in lay.p_entries:
        covered[s:s + n] += 1
    assert np.all(covered == 1)
    assert len(lay.p_names) == nlp.p.numel()


def test_typed_accessors(nlp):
    lay = nlp.layout
    s = lay.param("k", "MP")
    assert s.stop - s.start == 1
    assert (nlp.lbx[s][0], nlp.ubx[s][0]) == PARAM_SPECS["k"].fit_bounds
    assert not lay.has_param("k", "LP") and lay.has_param("td_angle", "LP")
    for i, pb in enumerate(lay.phases):
        assert pb.index == i and pb.X.stop - pb.X.start == pb.N * pb.nd
        assert pb.Zc.stop - pb.Zc.start == pb.N * nlp.colloc.degree * pb.na
        assert pb.na == 2 if i % 3 == 1 else pb.na == 1  # one algebraic COP per stance leg
    assert lay.first_cop is not None and lay.apex_law is None
    assert lay.p_td("MP0") is not None and lay.theta_td("MP0") is None  # angle touchdown
    # symbols behind the slices: the x entries of a block are its variables
    assert str(nlp.x[lay.apex_vx.start]) == "apex:vx"


def test_parameter_vector_by_key(nlp):
    prof = COP_PROFILE.example({"td_angle": 0.33})
    params = Params.from_dict({"k": {"MP": 21.0, "LP": 25.0}, "td_angle": 0.33,
                               "cop_profile": {"MP": prof, "LP": prof}}, ("MP", "LP"))
    p = nlp.parameter_vector(params, 0.3, {("test", "w"): [0.0, 7.0]})
    lay = nlp.layout
    assert p[lay.p_slice(ParamKey("param", "k", "LP"))] == pytest.approx([25.0])
    assert p[lay.p_slice(ParamKey("given", "k", "MP"))] == pytest.approx([21.0])
    assert p[lay.p_slice(ParamKey("gait", "apex_speed"))] == pytest.approx([0.3])
    assert p[lay.p_slice(ParamKey.hook(("test", "w")))] == pytest.approx([0.0, 7.0])
    data = p[lay.p_slice(ParamKey("data", "cop_profile", "LP"))]
    assert data == pytest.approx(params.leg_data("cop_profile", "LP"))
    with pytest.raises(ValueError, match="has no value"):
        nlp.parameter_vector(params, 0.3, {})


def test_builder_merges_adjacent_groups():
    b = NLPBuilder()
    x = b.var("x", 3)
    b.constrain("a", x[0])
    b.constrain("a", x[1])
    b.constrain("b", x[2], 0, ca.inf)
    assert [(g.name, g.start, g.stop, g.kind) for g in b.groups] == [("a", 0, 2, "eq"), ("b", 2, 3, "ineq")]
    assert b.slice("x") == slice(0, 3)
