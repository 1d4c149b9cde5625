"""The variational return-map Jacobian (fixed pivot) against an independent computation.

The reference is built here from scratch: central differences of full re-simulations with
scipy's adaptive DOP853 and its own event location (``simulate(method="dop853")``, not the
chunked ``rk`` integrator whose steps the variational Jacobian differentiates), at two step
sizes combined by Richardson extrapolation (truncation error O(h^4) instead of O(h^2)), each
perturbed apex at the energy of the periodic one.  Gaits: symmetric fixed-pivot gaits of the
geyer_2006 case at several (k~, theta_td), stable and unstable (|lambda| from 0.91 to ~10), and
the asymmetric fixed pivot (two-step map).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from slipfit.models.case import ApexState
from slipfit.models.params import ModelConfig
from slipfit.models.simulate import apex_energy_vx, simulate
from slipfit.models.stability import (return_map_eigenvalues, return_map_jacobian,
                                      return_map_jacobian_variational, variational_supported)
from slipfit.ocp import cases
from slipfit.ocp.solve import GaitProblem

#: (k~, theta_td in degrees) of symmetric geyer_2006 gaits: two stable, three unstable.
SYMMETRIC = [(17.69, 19.87), (16.41, 21.15), (20.0, 20.0), (30.0, 18.0), (36.92, 19.62)]


def _energy(cfg: ModelConfig, par, a: ApexState) -> float:
    """E = vx^2/2 + y + k (1 - l)^2 / 2 + k_nl (1 - l)^4 / 4 at an apex (eq. 3.1, written out)."""
    lp = par.leg(a.leg)
    c = 1 - math.hypot(a.dx, a.y)
    return a.vx ** 2 / 2 + a.y + lp["k"] * c ** 2 / 2 + lp["k_nl"] * c ** 4 / 4


def _dop853_map(cfg, par, a: ApexState, dx: float, y: float, E: float, steps: int) -> np.ndarray:
    start = ApexState(a.leg, dx, y, apex_energy_vx(cfg, par, a.leg, dx, y, E), 0.0, 0.0,
                      a.theta_td)
    g = simulate(cfg, par, start, steps, method="dop853")
    assert g.ok, g.status
    end = g.apexes[-1]
    return np.array([end.dx, end.y])


def _reference_jacobian(cfg, par, a: ApexState, steps: int) -> np.ndarray:
    E = _energy(cfg, par, a)

    def central(h: float) -> np.ndarray:
        J = np.empty((2, 2))
        for k, (ddx, dy) in enumerate(((h, 0.0), (0.0, h))):
            fp = _dop853_map(cfg, par, a, a.dx + ddx, a.y + dy, E, steps)
            fm = _dop853_map(cfg, par, a, a.dx - ddx, a.y - dy, E, steps)
            J[:, k] = (fp - fm) / (2 * h)
        return J

    return (4 * central(1e-5) - central(2e-5)) / 3


def _solved(case: dict):
    res = GaitProblem(case).solve()
    assert res.solved, res.message
    return res


def _check(res, steps: int) -> None:
    cfg, par, a = res.case.config, res.params, res.apex
    assert variational_supported(cfg)
    J = return_map_jacobian_variational(cfg, par, a, gait=res.gait)
    ref = _reference_jacobian(cfg, par, a, steps)
    scale = max(1.0, float(np.max(np.abs(ref))))
    assert np.max(np.abs(J - ref)) <= 2e-6 * scale, (J, ref)
    lam, lam_ref = np.abs(np.linalg.eigvals(J)), np.abs(np.linalg.eigvals(ref))
    assert np.max(lam) == pytest.approx(np.max(lam_ref), rel=1e-6)
    assert (np.max(lam) < 1) == (np.max(lam_ref) < 1)
    # without the verification gait it simulates its own: the same Jacobian
    assert np.allclose(return_map_jacobian_variational(cfg, par, a), J, rtol=0, atol=1e-9)
    # and the map's "auto" method is this one for the fixed pivot
    auto = return_map_eigenvalues(cfg, par, a, method="auto", gait=res.gait)
    assert np.allclose(np.sort(np.abs(auto)), np.sort(lam), atol=1e-12)


@pytest.mark.parametrize("k, th_deg", SYMMETRIC)
def test_variational_jacobian_matches_dop853_central_differences(k, th_deg):
    case = cases.geyer_2006_case()
    case["params"] = {"k": k, "td_angle": math.radians(th_deg)}
    res = _solved(case)
    _check(res, 1)


def test_variational_jacobian_of_the_asymmetric_two_step_map():
    res = _solved(cases.asymmetric_fixed_case())
    assert not res.case.config.symmetric
    _check(res, 2)


def test_gaits_cover_stable_and_unstable():
    # the parametrised gaits are meant to span both verdicts: check it from the references
    radii = []
    for k, th_deg in (SYMMETRIC[0], SYMMETRIC[-1]):
        case = cases.geyer_2006_case()
        case["params"] = {"k": k, "td_angle": math.radians(th_deg)}
        res = _solved(case)
        ref = _reference_jacobian(res.case.config, res.params, res.apex, 1)
        radii.append(float(np.max(np.abs(np.linalg.eigvals(ref)))))
    assert radii[0] < 1 < radii[1]


def test_variational_is_more_accurate_than_the_central_differences():
    # at a strongly unstable gait the central differences' truncation error (h = 1e-5) shows
    case = cases.geyer_2006_case()
    case["params"] = {"k": 36.92, "td_angle": math.radians(19.62)}
    res = _solved(case)
    cfg, par, a = res.case.config, res.params, res.apex
    ref = _reference_jacobian(cfg, par, a, 1)
    err_var = np.max(np.abs(return_map_jacobian_variational(cfg, par, a, gait=res.gait) - ref))
    err_cd = np.max(np.abs(return_map_jacobian(cfg, par, a) - ref))
    assert err_var < 0.1 * err_cd


def test_other_models_fall_back_to_central_differences():
    res = _solved(cases.omega1_case())
    cfg, par, a = res.case.config, res.params, res.apex
    assert not variational_supported(cfg)
    with pytest.raises(ValueError, match="fixed pivot"):
        return_map_jacobian_variational(cfg, par, a)
    auto = return_map_eigenvalues(cfg, par, a, method="auto", gait=res.gait)
    central = return_map_eigenvalues(cfg, par, a)
    assert np.allclose(np.sort_complex(auto), np.sort_complex(central), atol=0)


def test_a_gait_from_another_apex_is_refused():
    res = _solved(cases.geyer_2006_case())
    cfg, par, a = res.case.config, res.params, res.apex
    other = ApexState(a.leg, a.dx, a.y + 1e-3, a.vx, a.cop_progress, a.cop_speed, a.theta_td)
    with pytest.raises(ValueError, match="does not start at apex"):
        return_map_jacobian_variational(cfg, par, other, gait=res.gait)
    with pytest.raises(ValueError, match="method"):
        return_map_eigenvalues(cfg, par, a, method="forward")
