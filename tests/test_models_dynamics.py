"""The one symbolic source of the dynamics (models/dynamics.py) against hand-written formulas of
SPEC section 2 and finite differences of the COP laws, for every registered COP law."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from slipfit.models.dynamics import apex_energy, phase_model
from slipfit.models.laws import COP_LAWS, STANCE_COMMON, stance_constants

RNG = np.random.default_rng(7)


def _constants(law, p_td, theta_td, k, k_nl):
    lp = {"k": k, "k_nl": k_nl, **{p.name: p.default for p in law.params},
          **dict(law.example_values)}
    data = law.data.parse(law.data.example({"td_angle": theta_td, **lp}), "example") if law.data else ()
    return stance_constants(law, p_td, theta_td, lp, data), lp


@pytest.mark.parametrize("name", list(COP_LAWS))
def test_stance_constant_layout_comes_from_the_record(name):
    law = COP_LAWS[name]
    names = law.stance_constant_names()
    assert names[:len(STANCE_COMMON)] == STANCE_COMMON
    assert len(names) == law.n_const == len(set(names))
    for n_stance in (1, 2):
        assert phase_model(name, n_stance).nc == n_stance * law.n_const
    with pytest.raises(ValueError, match="n_stance"):
        phase_model(name, 3)


@pytest.mark.parametrize("name", list(COP_LAWS))
def test_forces_energy_and_cop_speed_by_hand(name):
    law = COP_LAWS[name]
    pm = phase_model(name, 2)
    theta_td = 0.3
    c1, lp = _constants(law, -0.2, theta_td, 21.0, 3.0)
    c2, _ = _constants(law, 0.25, theta_td, 24.0, 0.0)
    x, y, vx, vy = 0.02, 0.955, 0.4, -0.05
    states = [0.01, 0.03] * 2 if law.is_differential else []
    xd = np.array([x, y, vx, vy] + states)
    # an algebraic COP: solve its residual by bracketing (independent of the model's Newton)
    za, p = [], []
    for j, c in enumerate((c1, c2)):
        p_td = c[0]
        if law.is_algebraic:
            one = phase_model(name, 1)
            g = lambda q: float(one.alg(xd[:4], [q], c)[0])
            pj = brentq(g, p_td - 0.049, p_td + 0.149, xtol=1e-15)  # inside the tan main branch
            za.append(pj)
        else:
            pj = p_td + (states[2 * j] if law.is_differential else 0.0)
        p.append(pj)
    ks = [(21.0, 3.0), (24.0, 0.0)]
    ax, ay, E = 0.0, -1.0, 0.5 * (vx**2 + vy**2) + y
    grf = []
    for pj, (k, knl) in zip(p, ks):
        l = math.hypot(x - pj, y)
        F = k * (1 - l) + knl * (1 - l) ** 3
        grf += [F * (x - pj) / l, F * y / l]
        ax += F * (x - pj) / l
        ay += F * y / l
        E += k * (1 - l) ** 2 / 2 + knl * (1 - l) ** 4 / 4
    c = np.concatenate([c1, c2])
    ode = np.asarray(pm.ode(xd, za, c)).ravel()
    assert ode[:4] == pytest.approx([vx, vy, ax, ay], abs=1e-12)
    assert np.asarray(pm.grf(xd, za, c)).ravel() == pytest.approx(grf, abs=1e-12)
    assert np.asarray(pm.cop(xd, za, c)).ravel() == pytest.approx(p, abs=1e-12)
    assert float(pm.energy(xd, za, c)) == pytest.approx(E, abs=1e-12)
    if law.is_algebraic:
        # dp/dt: the COP on the law after a small step of the COM along its velocity
        one = phase_model(name, 1)
        h = 1e-6
        for j, cj in enumerate((c1, c2)):
            def cop_at(s):
                st = xd[:4] + s * np.array([vx, vy, 0, 0])
                return brentq(lambda q: float(one.alg(st, [q], cj)[0]), p[j] - 0.01, p[j] + 0.01,
                              xtol=1e-15)
            fd = (cop_at(h) - cop_at(-h)) / (2 * h)
            assert float(pm.cop_speed(xd, za, c)[j]) == pytest.approx(fd, abs=1e-6)
        jd = np.diag(np.asarray(pm.alg_jac(xd, za, c)))
        for j, cj in enumerate((c1, c2)):
            g = lambda q: float(one.alg(xd[:4], [q], cj)[0])
            assert jd[j] == pytest.approx((g(p[j] + 1e-7) - g(p[j] - 1e-7)) / 2e-7, rel=1e-5)


def test_apex_energy_by_hand():
    dx, y, vx, k, knl = 0.03, 0.96, 0.33, 18.0, 40.0
    l = math.hypot(dx, y)
    want = vx**2 / 2 + y + k * (1 - l) ** 2 / 2 + knl * (1 - l) ** 4 / 4
    assert apex_energy(dx, y, vx, k, knl) == pytest.approx(want, abs=1e-14)
