"""Collocation coefficients of the per-interval integrator (Legendre or Radau points)."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Collocation:
    """Lagrange collocation on ``[0, 1]`` with ``degree`` interior points.

    ``C[r, j]``: derivative at point j of basis r (r = 0 is the interval start);
    ``D[r]``: value of basis r at the interval end; ``B[r]``: quadrature weights;
    ``tau``: the points including 0.
    """

    degree: int
    scheme: str
    tau: np.ndarray
    C: np.ndarray
    D: np.ndarray
    B: np.ndarray

    @property
    def order(self) -> int:
        """Order of accuracy at the mesh points (2K for Legendre, 2K - 1 for Radau)."""
        return 2 * self.degree if self.scheme == "legendre" else 2 * self.degree - 1


@lru_cache(maxsize=None)
def collocation(degree: int = 3, scheme: str = "legendre") -> Collocation:
    """Coefficients of a collocation scheme (``scheme`` in {"legendre", "radau"})."""
    if degree < 1:
        raise ValueError(f"collocation degree must be >= 1, got {degree}")
    tau = np.append(0.0, ca.collocation_points(degree, scheme))
    n = degree + 1
    C = np.zeros((n, n))
    D = np.zeros(n)
    B = np.zeros(n)
    for r in range(n):
        basis = np.poly1d([1.0])
        for s in range(n):
            if s != r:
                basis *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
        D[r] = basis(1.0)
        deriv = np.polyder(basis)
        for j in range(n):
            C[r, j] = deriv(tau[j])
        B[r] = np.polyint(basis)(1.0)
    return Collocation(degree, scheme, tau, C, D, B)
