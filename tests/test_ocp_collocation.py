"""Collocation coefficients (ocp/collocation.py): exact on polynomials up to their degree, and the
quadrature order of Legendre and Radau points."""
from __future__ import annotations

import numpy as np
import pytest

from slipfit.ocp.collocation import collocation


@pytest.mark.parametrize("scheme", ["legendre", "radau"])
@pytest.mark.parametrize("K", [1, 2, 3, 4])
def test_differentiation_interpolation_and_quadrature(scheme, K):
    c = collocation(K, scheme)
    assert c.tau[0] == 0 and np.all(np.diff(c.tau) > 0) and c.tau[-1] <= 1
    for deg in range(K + 1):  # the basis represents every polynomial of degree <= K exactly
        vals = c.tau ** deg
        dvals = deg * c.tau ** (deg - 1) if deg else np.zeros_like(c.tau)
        assert vals @ c.C == pytest.approx(dvals, abs=1e-10)
        assert vals @ c.D == pytest.approx(1.0, abs=1e-12)
    # quadrature exact up to degree 2K - 1 (Legendre, with the start point) / 2K - 2 (Radau)
    top = 2 * K - 1 if scheme == "legendre" else 2 * K - 2
    for deg in range(min(top, K) + 1):
        assert (c.tau ** deg) @ c.B == pytest.approx(1.0 / (deg + 1), abs=1e-12)
    assert c.order == (2 * K if scheme == "legendre" else 2 * K - 1)


def test_bad_degree():
    with pytest.raises(ValueError, match="degree must be >= 1"):
        collocation(0)
