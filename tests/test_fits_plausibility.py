"""Plausibility (issue 12): checks reported with margins on every fit, NLP constraints on request.

Subject: the independent walker's fixed-pivot VBLA gait (tests/_indep_walker.py).  Unconstrained,
the fit reproduces it; with a COM-excursion bound 20 % below the excursion that fit walks with,
the constrained fit must walk inside it (re-simulated), the bound active, and the margins say so.
"""
from __future__ import annotations

import pytest

from slipfit.fits.fitting.fit import fit
from slipfit.fits.fitting.plausibility import PlausibilityOptions

from _indep_walker import Leg, subject  # registered by conftest.py


@pytest.fixture(scope="module")
def vbla():
    leg = Leg(k=22.0, cop="fixed", touchdown="vbla", rho=0.3)
    subj, _ = subject({"R": leg, "L": leg}, "R", vx=0.35, guess=(0.0, 0.97))
    subj.update(model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
                params={"k": 16.0, "rho": 0.2})
    return subj


def _check(res, name):
    return next(c for c in res.plausibility["checks"] if c["name"] == name)


def test_checks_reported_then_constrained(vbla):
    free = ["k", "rho"]
    res = fit(vbla, free=free, starts=1, identifiability=False)
    assert res.solved, res.message
    assert not res.config.plausibility.constrain  # the default reports, does not constrain
    names = {c["name"] for c in res.plausibility["checks"]}
    assert {"com_excursion", "fy_single_support.R"} <= names
    exc = _check(res, "com_excursion")["value"]  # l0 = 1 m: metres
    assert 0 < exc < 0.08 and _check(res, "com_excursion")["inside"]
    bound = 0.8 * exc
    # the same bound, reported only: the unconstrained gait is outside it, and says so
    rep = fit(vbla, free=free, starts=1, identifiability=False,
              plausibility={"com_excursion_max_m": bound})
    assert rep.solved and "com_excursion" in rep.plausibility["violated"]
    assert any("outside the plausibility bounds" in n for n in rep.notes)
    # ... and constrained: the re-simulated gait walks within it, the bound active
    con = fit(vbla, free=free, starts=1, identifiability=False,
              plausibility={"constrain": True, "com_excursion_max_m": bound})
    assert con.solved, con.message
    c = _check(con, "com_excursion")
    assert c["inside"] and c["value"] <= bound * 1.01
    assert c["value"] > bound * 0.95  # active: the data pull the gait to the bound
    assert con.to_dict()["plausibility"]["options"]["constrain"] is True


@pytest.mark.parametrize("raw, field", [({"foot_lenght": 0.2}, "foot_lenght"),
                                        ({"com_excursion_max_m": -1}, "com_excursion_max_m"),
                                        ({"constrain": "yes"}, "constrain"), (3, "plausibility")])
def test_bad_plausibility_option_names_the_field(raw, field):
    with pytest.raises(ValueError, match=field):
        PlausibilityOptions.from_option(raw)
