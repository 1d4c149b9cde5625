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
from .dynamics import apex_energy, apex_energy_gradient
from .integrate import rk_sensitivity
from .laws import LawKind
from .params import ModelConfig, Params
from .simulate import Gait, apex_energy_vx, simulate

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


def variational_supported(config: ModelConfig) -> bool:
    """Whether :func:`return_map_jacobian_variational` handles ``config``: the fixed pivot (no
    COP states, no algebraic COP) under a touchdown law whose angle does not depend on the state
    (``angle``).  Other models use the central differences of :func:`return_map_jacobian`."""
    return config.cop_law.kind == LawKind.FIXED and not config.touchdown_law.state_dependent


#: Event rows of the phases (:func:`slipfit.models.integrate.rk_functions`' ``ev``): single
#: support ends at touchdown (row 0), double support at the trailing leg's lift-off (row 1),
#: and the apex is vy = 0 (row 3 of a single support).
_TD_ROW, _LO_ROW, _APEX_ROW = 0, 1, 3


def return_map_jacobian_variational(config: ModelConfig, params: Params, apex: ApexState,
                                    steps: int | None = None, *,
                                    gait: Gait | None = None) -> np.ndarray:
    """Jacobian of :func:`apex_return_map` at ``apex`` by the variational equations of the
    simulation's own Runge-Kutta steps (fixed pivot, :func:`variational_supported`).

    One simulation (``gait``, or a new one) is differentiated step by step: the derivatives of
    each DOP853 step of the ``rk`` integrator with respect to its start state, the stance
    constants (the touchdown COP) and the step size are CasADi Jacobians of the same symbolic
    step (:func:`slipfit.models.integrate.rk_sensitivity`, one call per phase).  At touchdown,
    lift-off and the final apex the event time moves with the state (implicit function theorem
    on the event function); the touchdown COP p_j = x + sin(theta_td,j) moves with x.  The step
    sizes are held (their choice changes the result only at the integration tolerance), so the
    result is the derivative of the simulated map to about the simulator's rtol, without the
    step-size noise that limits the central differences of :func:`return_map_jacobian` (~1e-6)
    and without their O(h^2) truncation error (up to ~1e-3 at |lambda| ~ 10 with h = 1e-5).

    The final apex is the maximum of y the simulation chose (the highest of the step); the
    Jacobian is that of the section vy = 0 through it.  Where a gait has two maxima of nearly
    the same height in one single support, the highest-maximum map jumps under a small
    perturbation and central differences straddle the jump (they grow like 1/h: seen at
    k~ = 11.3, theta_td = 24.5 deg, two maxima 5e-8 apart), while this Jacobian stays that of
    one smooth section of the periodic orbit.

    Parameters
    ----------
    config, params, apex, steps
        As :func:`apex_return_map`.
    gait : Gait, optional
        An ``rk`` simulation from ``apex`` with at least ``steps`` steps (e.g. the verification
        re-simulation of a solved gait); simulated here when omitted.

    Returns
    -------
    ndarray, shape (2, 2)
        d(dx, y)_next / d(dx, y) at the energy of ``apex`` (:func:`coordinate_names`).

    Raises
    ------
    ValueError
        ``config`` is not supported, or ``gait`` does not start at ``apex``.
    RuntimeError
        The gait falls before the final apex.
    """
    if not variational_supported(config):
        raise ValueError(f"the variational return map needs the fixed pivot under a state-"
                         f"independent touchdown law, not cop={config.cop!r}, touchdown="
                         f"{config.touchdown!r}")
    n = _default_steps(config, steps)
    if gait is None:
        gait = simulate(config, params, apex, n)
    if not gait.ok:
        raise RuntimeError(f"return map undefined: {gait.status}")
    if gait.method != "rk" or len(gait.apexes) < n + 1:
        raise ValueError(f"gait must be an rk simulation of >= {n} steps")
    a0 = gait.apexes[0]
    if a0.leg != apex.leg or not np.allclose(apex_coordinates(config, a0),
                                             apex_coordinates(config, apex), rtol=0, atol=1e-12):
        raise ValueError("gait does not start at apex")
    lp = params.leg(apex.leg)
    g = apex_energy_gradient(apex.dx, apex.y, apex.vx, lp["k"], lp["k_nl"])
    # d(state)/d(dx, y) at the start: x = 0, y, vx on the energy, vy = 0; p_td = -dx
    dX = np.array([[0.0, 0.0], [0.0, 1.0], [-g[0] / g[2], -g[1] / g[2]], [0.0, 0.0]])
    dp = {apex.leg: np.array([-1.0, 0.0])}
    t_apex = gait.apex_events()[n]["t"]
    phases = gait.phases[:2 * n + 1]  # SS, DS, ..., SS of the final apex
    for k, ph in enumerate(phases):
        final = k == len(phases) - 1
        dX = _phase_variation(ph, dX, dp, t_apex if final else None)
        if ph.kind == "SS" and not final:  # touchdown of the other leg: p = x + sin(theta_td)
            dp[gait.phases[k + 1].legs[1]] = dX[0].copy()
    leg = phases[-1].legs[0]
    return np.vstack([dX[0] - dp[leg], dX[1]])


def _phase_variation(ph, dX: np.ndarray, dp: dict[str, np.ndarray],
                     t_end: float | None) -> np.ndarray:
    """d(state at the phase's end)/d(coordinates) from d(start state) ``dX`` and the touchdown
    COPs' ``dp`` (per stance leg), through the phase's recorded steps; the end is its terminal
    event, or the apex at ``t_end`` (a time inside the phase)."""
    d = ph._dense
    integ, T, X, Z = d.integ, d.T, d.X, d.Z
    sens = rk_sensitivity(*integ.key, m=dX.shape[1])
    nc1 = sens.nc // len(ph.legs)
    dc = np.zeros((sens.nc, dX.shape[1]))
    for i, leg in enumerate(ph.legs):
        dc[i * nc1] = dp[leg]  # p_td is each leg's first stance constant
    S = np.diff(T)
    if t_end is None:
        row = _TD_ROW if ph.kind == "SS" else _LO_ROW
        x_ref = X[:, -1]
    else:
        row = _APEX_ROW
        j = int(np.clip(np.searchsorted(T, t_end, "right") - 1, 0, T.size - 2))
        S = np.append(S[:j], t_end - T[j])
        x_ref = None
    m = S.size
    par = integ.par(0.0)
    dX = sens.propagate(dX, X[:, :m - 1], Z[:, :m - 1], par, S[:m - 1], dc)
    last = sens.at(X[:, m - 1], Z[:, m - 1], par, S[-1])
    Fs = last["Fs"][:, 0]
    v = last["Fx"] @ dX + last["Fc"] @ dc
    ev_x, ev_c = last["ev_x"][row], last["ev_c"][row]
    den = float(ev_x @ Fs)
    if not np.isfinite(den) or den == 0:
        raise RuntimeError(f"return map undefined: the {ph.kind} phase's end event is tangent")
    ds = -(ev_x @ v + ev_c @ dc) / den
    xe = last["x"][:, 0]
    if x_ref is not None and not np.allclose(xe, x_ref, rtol=0, atol=1e-9):
        raise RuntimeError(f"the {ph.kind} phase's end state is not its last recorded step")
    if abs(last["ev"][row, 0]) > 1e-9:
        raise RuntimeError(f"the {ph.kind} phase does not end on its event (g = "
                           f"{last['ev'][row, 0]:.3g})")
    return v + np.outer(Fs, ds)


def return_map_eigenvalues(config: ModelConfig, params: Params, apex: ApexState,
                           steps: int | None = None, *, h: float = DEFAULT_H,
                           method: str = "central", gait: Gait | None = None) -> np.ndarray:
    """Eigenvalues of the return map's Jacobian (stable if all |lambda| < 1).

    ``method``: ``"central"`` (:func:`return_map_jacobian`, step ``h``), ``"variational"``
    (:func:`return_map_jacobian_variational`, from ``gait`` when given) or ``"auto"``
    (variational where :func:`variational_supported`, else central).
    """
    if method not in ("central", "variational", "auto"):
        raise ValueError(f"method = {method!r} is not 'central', 'variational' or 'auto'")
    if method == "variational" or (method == "auto" and variational_supported(config)):
        J = return_map_jacobian_variational(config, params, apex, steps, gait=gait)
    else:
        J = return_map_jacobian(config, params, apex, steps, h=h)
    return np.linalg.eigvals(J)
