"""Apex return map of the Geyer gait (thesis sec. 3.3, appendix A.3)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from slipfit.models import ApexState, ModelConfig, Params
from slipfit.models.stability import (apex_coordinates, apex_return_map, return_map_eigenvalues,
                                      return_map_jacobian)

K, TH, E = 14000 / (80 * 9.81), math.radians(21.0), 816 / (80 * 9.81)


def apex(y: float, dx: float = 0.0) -> ApexState:
    l = math.hypot(dx, y)
    return ApexState("R", dx, y, math.sqrt(2 * (E - y - K * (1 - l) ** 2 / 2)))


@pytest.fixture(scope="module")
def fixed_point():
    cfg = ModelConfig()
    par = Params.from_dict({"k": K, "td_angle": TH}, cfg.legs, True)
    y = brentq(lambda y: apex_return_map(cfg, par, apex(y))[0], 0.965, 0.975, xtol=1e-13)
    return cfg, par, apex(y)


def test_return_map_fixed_point(fixed_point):
    cfg, par, a = fixed_point
    z = apex_coordinates(cfg, a)
    assert np.max(np.abs(apex_return_map(cfg, par, a) - z)) < 1e-8
    # two steps of the symmetric map = the one-step map applied twice
    assert np.max(np.abs(apex_return_map(cfg, par, a, 2) - z)) < 1e-8


def test_return_map_eigenvalues(fixed_point):
    cfg, par, a = fixed_point
    lam = return_map_eigenvalues(cfg, par, a)
    assert lam.shape == (2,) and np.all(np.isfinite(lam))
    # step-size independence of the central differences (accuracy ~1e-6 documented)
    lam2 = return_map_eigenvalues(cfg, par, a, h=1e-4)
    assert np.allclose(np.sort_complex(lam), np.sort_complex(lam2), atol=1e-4)
    # the Jacobian predicts the map of a small perturbation (at the same energy)
    J = return_map_jacobian(cfg, par, a)
    d = np.array([2e-4, -3e-4])
    pert = apex(a.y + d[1], a.dx + d[0])
    got = apex_return_map(cfg, par, pert) - apex_coordinates(cfg, a)
    # (second-order remainder ~ |d|^2 * curvature ~ 1e-5, against a first-order change ~ 1e-3)
    assert np.allclose(got, J @ d, atol=2e-5)
