"""Apex return map and its eigenvalues (thesis sec. 3.3 and appendix A.3).

Coordinates of the Poincare section "apex" (vy = 0, highest point of single support):

- a COP law that conserves energy (the fixed pivot): ``(dx, y)`` at the energy of the given apex
  (vx follows from E), as the thesis' 2 x 2 Jacobian of (Delta x, y).  Using vx as well would
  only add the trivial eigenvalue 1 of the conserved energy.
- a moving COP (tan, omega1, omega2, ...): ``(dx, y, vx)``, then the law's own states (omega1:
  ``(cop_progress, cop_speed)``).  Energy is not conserved, so vx is a coordinate.

The coordinates come from the COP law's record (:meth:`CopLaw.return_map_coordinates`).

The map sends an apex on leg i to the next apex on the same footing: one step for a symmetric
gait (identical legs: the state relative to the new stance COP is compared, the leg name changes),
two steps for an asymmetric gait (back on leg i).  A fixed point is a periodic gait; it is stable if
every eigenvalue of the map's Jacobian lies inside the unit circle.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .case import ApexState
from .dynamics import apex_energy
from .params import ModelConfig, Params
from .simulate import apex_energy_vx, simulate

DEFAULT_H = 1e-5
"""Central-difference step of :func:`return_map_jacobian`.  With the simulator's rtol = 1e-11 the
round-off part of the error is ~ 1e-11 / h = 1e-6 and the truncation part ~ h^2 = 1e-10, so the
Jacobian entries (and well-separated eigenvalues) are accurate to about 1e-6."""


def coordinate_names(config: ModelConfig) -> tuple[str, ...]:
    """Names of the return-map coordinates of ``config`` (see module docstring)."""
    return config.cop_law.return_map_coordinates()


def apex_coordinates(config: ModelConfig, apex: ApexState) -> np.ndarray:
    """The return-map coordinates of an apex state."""
    return np.array([getattr(apex, n) for n in coordinate_names(config)], dtype=float)


def _default_steps(config: ModelConfig, steps: int | None) -> int:
    if steps is None:
        return 1 if config.symmetric else 2
    if steps not in (1, 2):
        raise ValueError(f"steps = {steps!r} must be 1 (symmetric gait) or 2")
    if steps == 1 and not config.symmetric:
        raise ValueError("a one-step return map needs a symmetric gait (identical legs)")
    return steps


def _apex_from(config: ModelConfig, params: Params, base: ApexState, z: np.ndarray,
               energy: float | None) -> ApexState:
    names = coordinate_names(config)
    vals = dict(zip(names, (float(v) for v in z)))
    if config.cop_law.conserves_energy:
        vals["vx"] = apex_energy_vx(config, params, base.leg, vals["dx"], vals["y"], energy)
    return replace(base, **vals)


def _energy(config: ModelConfig, params: Params, apex: ApexState) -> float | None:
    if not config.cop_law.conserves_energy:
        return None
    lp = params.leg(apex.leg)
    return apex_energy(apex.dx, apex.y, apex.vx, lp["k"], lp["k_nl"])


def apex_return_map(config: ModelConfig, params: Params, apex: ApexState,
                    steps: int | None = None, *, rtol: float = 1e-11,
                    atol: float = 1e-12) -> np.ndarray:
    """Coordinates of the apex ``steps`` steps after ``apex`` (1 if symmetric else 2).

    Parameters
    ----------
    config, params : ModelConfig, Params
    apex : ApexState
        Start apex (non-dimensional).
    steps : {1, 2} or None
        Steps of the map; default 1 for symmetric, 2 for asymmetric gaits.

    Returns
    -------
    ndarray
        :func:`apex_coordinates` of the final apex (see :func:`coordinate_names`).

    Raises
    ------
    RuntimeError
        If the gait falls before the final apex (the message names the event).
    """
    n = _default_steps(config, steps)
    gait = simulate(config, params, apex, n, rtol=rtol, atol=atol)
    if not gait.ok:
        raise RuntimeError(f"return map undefined: {gait.status}")
    return apex_coordinates(config, gait.apexes[-1])


def return_map_jacobian(config: ModelConfig, params: Params, apex: ApexState,
                        steps: int | None = None, *, h: float = DEFAULT_H) -> np.ndarray:
    """Jacobian of :func:`apex_return_map` at ``apex`` by central differences of step ``h``.

    For the fixed pivot the perturbed apexes keep the energy of ``apex``.  Accuracy ~1e-6 for the
    default ``h`` (see :data:`DEFAULT_H`).
    """
    E = _energy(config, params, apex)
    z0 = apex_coordinates(config, apex)
    J = np.empty((z0.size, z0.size))
    for k in range(z0.size):
        dz = np.zeros_like(z0)
        dz[k] = h
        fp = apex_return_map(config, params, _apex_from(config, params, apex, z0 + dz, E), steps)
        fm = apex_return_map(config, params, _apex_from(config, params, apex, z0 - dz, E), steps)
        J[:, k] = (fp - fm) / (2 * h)
    return J


def return_map_eigenvalues(config: ModelConfig, params: Params, apex: ApexState,
                           steps: int | None = None, *, h: float = DEFAULT_H) -> np.ndarray:
    """Eigenvalues of :func:`return_map_jacobian` (stable if all |lambda| < 1)."""
    return np.linalg.eigvals(return_map_jacobian(config, params, apex, steps, h=h))
