"""Phase plans (ocp/phases.py): the step of SPEC section 3, one step for symmetric gaits and two
for asymmetric ones (thesis Alg. 4)."""
from __future__ import annotations

from slipfit.ocp.phases import phase_plan


def test_symmetric_plan_is_one_step():
    p = phase_plan(("R", "L"), True)
    assert [(ph.kind, ph.end_event, p.stances[ph.event_stance].leg) for ph in p.phases] == [
        ("SS", "TD", "L"), ("DS", "LO", "R"), ("SS", "APEX", "L")]
    assert p.first == "R0" and p.last == "L1" and p.n_steps == 1
    assert p.phases[1].stances == ("R0", "L1")  # trailing first
    assert p.phases[1].label(p.stances) == "DS R+L, step 1"


def test_asymmetric_plan_returns_to_the_first_leg():
    p = phase_plan(("MP", "LP"), False, first_leg="LP")
    legs = [p.stances[ph.event_stance].leg for ph in p.phases]
    events = [ph.end_event for ph in p.phases]
    assert events == ["TD", "LO", "APEX"] * 2
    assert legs == ["MP", "LP", "MP", "LP", "MP", "LP"]
    assert p.first == "LP0" and p.last == "LP2" and p.n_steps == 2
    assert p.stances[p.first].leg == p.stances[p.last].leg == "LP"
    # every contact touches down once in the horizon except the one on the ground at the start
    assert sorted(s.step for s in p.stances.values()) == [0, 1, 2]
