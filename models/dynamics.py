"""The one symbolic source of the SLIP-COP dynamics (SPEC sections 2, 4, 5).

Everything here is a CasADi expression.  The NLP (``slipfit.ocp``) and the event-driven simulator
(:mod:`slipfit.models.simulate`) both build on :class:`PhaseModel`, so they can never disagree.
The COP laws' equations come from their records (:mod:`slipfit.models.laws`).

Vocabulary
----------
- COM state ``(x, y, vx, vy)``; a stance leg's COP ``p``; leg vector ``(x - p, y)``.
- Differential state of a phase: the COM state, then for every stance leg under a differential
  COP law its states (omega1: COP progress ``s = p - p_td`` and speed ``sdot``).
- Algebraic state of a phase: for every stance leg under an algebraic law its COP ``p``.
- Stance constants of a leg, fixed during one stance: :meth:`CopLaw.stance_constant_names`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from . import laws
from .laws import COP_LAWS, CopLaw, Stance, leg_geometry

__all__ = ["COM", "PhaseModel", "phase_model", "leg_force", "leg_grf", "spring_energy",
           "apex_energy"]

COM = ("x", "y", "vx", "vy")


def leg_force(l, k, k_nl):
    """Axial leg force F = k~(1 - l) + k~nl(1 - l)^3 in body weights (eq. 3.19)."""
    c = 1 - l
    return k * c + k_nl * c**3


def leg_grf(x, y, p, k, k_nl):
    """GRF of one leg on the body in body weights: ``(Fx, Fy, F, l)``."""
    dx, l, _ = leg_geometry(x, y, p)
    F = leg_force(l, k, k_nl)
    return F * dx / l, F * y / l, F, l


def spring_energy(l, k, k_nl):
    """Elastic energy k~(1-l)^2/2 + k~nl(1-l)^4/4 of one compressed leg."""
    c = 1 - l
    return k * c**2 / 2 + k_nl * c**4 / 4


def _stance_symbols(law: CopLaw, n: int):
    names = law.stance_constant_names()
    m = len(names)
    c = ca.SX.sym("c", n * m)
    per = [dict(zip(names, ca.vertsplit(c[i * m:(i + 1) * m]))) for i in range(n)]
    return c, per


@dataclass(frozen=True)
class PhaseModel:
    """Symbolic and numeric dynamics of one phase with ``n_stance`` legs under one COP law.

    Attributes (CasADi Functions, all of ``(xd, za, c)``)
    -------------------------------------------------
    ode : differential right-hand side, length ``nd``
    alg : algebraic residuals, length ``na`` (empty for fixed and differential laws)
    alg_jac : d alg / d za (diagonal: each leg's law involves its own COP only)
    cop : COP position of each stance leg
    cop_speed : dp/dt of each stance leg (implicit derivative for algebraic laws)
    grf : ``[Fx_1, Fy_1, Fx_2, Fy_2, ...]`` in body weights
    length : leg length of each stance leg
    energy : E of eq. 3.1 (kinetic + potential + springs)
    """

    cop_law: str
    n_stance: int
    nd: int
    na: int
    ode: ca.Function
    alg: ca.Function
    alg_jac: ca.Function
    cop: ca.Function
    cop_speed: ca.Function
    grf: ca.Function
    length: ca.Function
    energy: ca.Function

    @property
    def law(self) -> CopLaw:
        return COP_LAWS[self.cop_law]

    @property
    def nc(self) -> int:
        return self.n_stance * self.law.n_const


@lru_cache(maxsize=None)
def phase_model(cop_law: str, n_stance: int) -> PhaseModel:
    """Build (once, cached) the :class:`PhaseModel` of a COP law with 1 or 2 stance legs."""
    law = laws.cop_law(cop_law)
    if n_stance not in (1, 2):
        raise ValueError(f"n_stance must be 1 or 2, got {n_stance}")
    x, y, vx, vy = (ca.SX.sym(n) for n in COM)
    c, legs = _stance_symbols(law, n_stance)
    extra_d, za_list, p_list, stances = [], [], [], []
    for i, cst in enumerate(legs):
        states = {}
        if law.is_differential:
            states = {n: ca.SX.sym(f"{n}{i}") for n in law.states}
            extra_d += list(states.values())
        if law.is_algebraic:
            p = ca.SX.sym(f"p{i}")
            za_list.append(p)
        else:
            p = law.cop(Stance(x, y, vx, vy, None, cst, states))
        p_list.append(p)
        stances.append(Stance(x, y, vx, vy, p, cst, states))
    xd = ca.vertcat(x, y, vx, vy, *extra_d)
    za = ca.vertcat(*za_list) if za_list else ca.SX(0, 1)

    ax, ay = 0, -1
    grf, lengths, e_spring = [], [], 0
    for p, cst in zip(p_list, legs):
        fx, fy, _, l = leg_grf(x, y, p, cst["k"], cst["k_nl"])
        ax, ay = ax + fx, ay + fy
        grf += [fx, fy]
        lengths.append(l)
        e_spring = e_spring + spring_energy(l, cst["k"], cst["k_nl"])
    ode = [vx, vy, ax, ay]
    if law.is_differential:
        for st in stances:
            ode += list(law.state_rhs(st, ax))

    alg = [law.residual(st) for st in stances] if law.is_algebraic else []
    alg_v = ca.vertcat(*alg) if alg else ca.SX(0, 1)

    speeds = []
    for i, (p, st) in enumerate(zip(p_list, stances)):
        if law.is_algebraic:
            g = alg[i]
            gx, gy, gp = ca.gradient(g, x), ca.gradient(g, y), ca.gradient(g, p)
            speeds.append(-(gx * vx + gy * vy) / gp)
        else:
            speeds.append(law.cop_speed(st))
    ins, names = [xd, za, c], ["xd", "za", "c"]
    mk = lambda name, out: ca.Function(name, ins, [out], names, [name])
    jac = ca.jacobian(alg_v, za) if alg else ca.SX(0, 0)
    energy = (vx**2 + vy**2) / 2 + y + e_spring
    return PhaseModel(
        cop_law=law.name, n_stance=n_stance, nd=xd.numel(), na=za.numel(),
        ode=mk("ode", ca.vertcat(*ode)), alg=mk("alg", alg_v), alg_jac=mk("alg_jac", jac),
        cop=mk("cop", ca.vertcat(*p_list)), cop_speed=mk("cop_speed", ca.vertcat(*speeds)),
        grf=mk("grf", ca.vertcat(*grf)), length=mk("length", ca.vertcat(*lengths)),
        energy=mk("energy", energy),
    )


@lru_cache(maxsize=None)
def _apex_energy_function() -> ca.Function:
    dx, y, vx, k, k_nl = (ca.SX.sym(n) for n in ("dx", "y", "vx", "k", "k_nl"))
    l = ca.sqrt(dx**2 + y**2)
    return ca.Function("apex_energy", [dx, y, vx, k, k_nl], [vx**2 / 2 + y + spring_energy(l, k, k_nl)])


def apex_energy(dx: float, y: float, vx: float, k: float, k_nl: float) -> float:
    """Energy E (eq. 3.1) at an apex (vy = 0) with one stance leg, x - p = ``dx``."""
    return float(_apex_energy_function()(dx, y, vx, k, k_nl))


@lru_cache(maxsize=None)
def _apex_energy_gradient_function() -> ca.Function:
    f = _apex_energy_function()
    a = ca.SX.sym("a", 5)
    return ca.Function("apex_energy_grad", [a], [ca.gradient(f(*ca.vertsplit(a)), a)])


def apex_energy_gradient(dx: float, y: float, vx: float, k: float, k_nl: float) -> np.ndarray:
    """Gradient of :func:`apex_energy` with respect to (dx, y, vx) (same units as E per l0 and
    per sqrt(g l0))."""
    return np.asarray(_apex_energy_gradient_function()([dx, y, vx, k, k_nl])).ravel()[:3]
