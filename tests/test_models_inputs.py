"""Bad input is rejected with the field named; fallen gaits end with a named status."""
from __future__ import annotations

import math

import pytest

from slipfit.models import ApexState, ModelConfig, Params, parse_case
from slipfit.models.simulate import simulate, simulate_case

K, TH = 17.838939857288, math.radians(21.0)
LEGS = ("R", "L")


@pytest.mark.parametrize("name,value,field", [
    ("k", -3.0, "k.R"), ("k", float("nan"), "k.R"), ("k", 0.0, "k.R"),
    ("d", 0.0, "d.R"), ("d", -0.1, "d.R"), ("n_gamma", 2.0, "n_gamma.R"),
    ("n_gamma", 1.5, "n_gamma.R"), ("rho", 0.0, "rho.R"), ("rho", 1.0, "rho.R"),
    ("rho", 1.3, "rho.R"), ("td_angle", 0.0, "td_angle.R"), ("td_angle", math.pi / 2, "td_angle.R"),
    ("mu", -1.0, "mu.R"),
])
def test_bad_parameter_names_field_and_value(name, value, field):
    with pytest.raises(ValueError) as err:
        Params.from_dict({name: value}, LEGS)
    assert field in str(err.value) and repr(value) in str(err.value)


def test_bad_per_leg_and_law_names():
    with pytest.raises(ValueError, match="missing leg"):
        Params.from_dict({"k": {"R": 20.0}}, LEGS)
    with pytest.raises(ValueError, match=r"k\.L"):
        Params.from_dict({"k": {"R": 20.0, "L": -1.0}}, LEGS)
    with pytest.raises(ValueError, match="'heel'"):
        ModelConfig(cop="heel")
    with pytest.raises(ValueError, match="'spring'"):
        ModelConfig(touchdown="spring")
    with pytest.raises(ValueError, match="legs"):
        ModelConfig(legs=("R",))
    with pytest.raises(ValueError, match="differs per leg"):
        Params.from_dict({"k": {"R": 20.0, "L": 21.0}}, LEGS, symmetric=True)
    with pytest.raises(ValueError, match="stiffness"):
        Params.from_dict({"stiffness": 20.0}, LEGS)


def test_simulate_rejects_inconsistent_apex():
    cfg = ModelConfig(cop="tan", touchdown="vbla")
    par = Params.from_dict({"k": K}, cfg.legs, True)
    with pytest.raises(ValueError, match="theta_td"):
        simulate(cfg, par, ApexState("R", 0.0, 0.97, 0.35))
    cfg = ModelConfig()
    par = Params.from_dict({"k": K, "td_angle": TH}, cfg.legs, True)
    with pytest.raises(ValueError, match="cop_progress"):
        simulate(cfg, par, ApexState("R", 0.0, 0.97, 0.35, cop_progress=0.1))
    with pytest.raises(ValueError, match="steps"):
        simulate(cfg, par, ApexState("R", 0.0, 0.97, 0.35), 0)
    with pytest.raises(ValueError, match="apex.leg"):
        simulate(cfg, par, ApexState("X", 0.0, 0.97, 0.35))


def test_simulate_case_invalid_input_messages():
    base = {"model": {"cop": "fixed"}, "params": {"k": K, "td_angle": TH},
            "apex": {"leg": "R", "dx": 0.0, "y": 0.9708, "vx": 0.35}}
    bad = dict(base, params={"k": -1.0})
    r = simulate_case(bad)
    assert r["status"] == "invalid_input" and "k.R" in r["message"]
    r = simulate_case({k: v for k, v in base.items() if k != "apex"} | {"apex_speed": 0.3})
    assert r["status"] == "invalid_input" and "apex" in r["message"]
    r = simulate_case(dict(base, model={"cop": "tan", "legs": ["R"]}))
    assert r["status"] == "invalid_input" and "legs" in r["message"]
    r = simulate_case(dict(base, apex={"leg": "R", "dx": 0.0, "y": 0.9708}, energy=0.5))
    assert r["status"] == "invalid_input" and "energy" in r["message"]


def test_simulate_case_vx_from_energy():
    y, E = 0.9708, 1.0397553516819569
    case = {"model": {"cop": "fixed"}, "params": {"k": K, "td_angle": TH}, "energy": E,
            "apex": {"leg": "R", "dx": 0.0, "y": y}}
    r = simulate_case(case)
    assert r["status"] == "simulated", r["message"]
    vx = r["apex"]["vx"]
    assert vx**2 / 2 + y + K * (1 - y) ** 2 / 2 == pytest.approx(E, abs=1e-13)
    assert r["outputs"]["energy"] == pytest.approx(E, abs=1e-12)


def _fixed(**par):
    cfg = ModelConfig()
    return cfg, Params.from_dict({"k": K, "td_angle": TH} | par, cfg.legs, True)


@pytest.mark.parametrize("apex,par,kw,needle", [
    # vertical bouncing that never reaches the touchdown height
    (("R", 0.0, 0.95, 0.0), {}, {"max_time": 5.0}, "no touchdown of leg L in step 1"),
    # too fast for walking: the stance leg unloads (a flight phase)
    (("R", 0.0, 0.99, 1.5), {}, {}, "flight phase: stance leg R lifted off in single support"),
    # too soft a spring: the body sinks to the ground below the touchdown height
    (("R", 0.0, 0.9, 0.0), {"k": 1.01}, {}, "y reached 0 in single support of leg R"),
    # double support (0.52) longer than max_time (0.5): the trailing leg never lifts off in time
    (("R", 0.0, 0.970835, 0.3502389), {}, {"max_time": 0.5}, "no lift-off of leg R in step 1"),
    # slow start far ahead: the body swings back and the leading leg unloads first
    (("R", 0.1, 0.95, 0.02), {"td_angle": 0.4}, {}, "leading leg R lifted off in double support"),
])
@pytest.mark.parametrize("method", ["rk", "dop853"])  # both integrators name the same event
def test_fallen_gait_names_failed_event(apex, par, kw, needle, method):
    cfg, p = _fixed(**par)
    gait = simulate(cfg, p, ApexState(*apex), 2, method=method, **kw)
    assert not gait.ok
    assert gait.status.startswith("fell: ") and needle in gait.status
    with pytest.raises(RuntimeError, match="fell"):
        gait.outputs()
    d = gait.to_dict()
    assert d["status"] == "fell" and d["outputs"] is None and d["periodicity_residual"] is None


def test_parse_case_requires_fields():
    with pytest.raises(ValueError, match="apex.y"):
        parse_case({"model": {}, "params": {}, "apex": {"dx": 0.0, "vx": 0.3}})
    with pytest.raises(ValueError, match="not both"):
        parse_case({"apex_speed": 0.3, "energy": 1.0})
