"""The one symbolic source of the SLIP-COP dynamics (SPEC sections 2, 4, 5).

Everything here is a CasADi expression.  The NLP (``slipfit.ocp``) and the event-driven simulator
(:mod:`slipfit.models.simulate`) both build on :class:`PhaseModel`, so they can never disagree.

Vocabulary
----------
- COM state ``(x, y, vx, vy)``; a stance leg's COP ``p``; leg vector ``(x - p, y)``.
- Differential state of a phase: the COM state, then for every stance leg under ``omega1``
  its COP progress ``s = p - p_td`` and speed ``sdot``.
- Algebraic state of a phase: for every stance leg under ``tan`` or ``omega2`` its COP ``p``.
- Stance constants of a leg, fixed during one stance: see :data:`STANCE_CONST`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

STANCE_CONST = ("p_td", "theta_td", "k", "k_nl", "d", "n_gamma", "mu")
"""Per-stance constants: COP at touchdown, touchdown angle of this stance, and leg parameters."""

COM = ("x", "y", "vx", "vy")


def leg_geometry(x, y, p):
    """Leg vector from COP to COM: returns ``(dx, l, theta)`` with theta = atan2(x - p, y)."""
    dx = x - p
    l = ca.sqrt(dx**2 + y**2)
    return dx, l, ca.atan2(dx, y)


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


def tan_shape(theta_td, d, n_gamma):
    """``(alpha, gamma)`` of the tan law: gamma = 2 pi/(n_gamma d), alpha = theta_td/tan(gamma d/2)."""
    gamma = 2 * ca.pi / (n_gamma * d)
    alpha = theta_td / ca.tan(gamma * d / 2)
    return alpha, gamma


def tan_residual(x, y, p, p_td, theta_td, d, n_gamma):
    """Algebraic tan law (eq. 3.8-3.9) as g = theta - alpha tan(gamma (s - d/2)) = 0."""
    alpha, gamma = tan_shape(theta_td, d, n_gamma)
    _, _, theta = leg_geometry(x, y, p)
    return theta - alpha * ca.tan(gamma * (p - p_td - d / 2))


def tan_progress(theta, theta_td, d, n_gamma):
    """Explicit inverse of the tan law: COP progress s = p - p_td at leg angle theta."""
    alpha, gamma = tan_shape(theta_td, d, n_gamma)
    return d / 2 + ca.atan(theta / alpha) / gamma


def omega2_residual(x, y, p, p_td, theta_td, mu):
    """Algebraic omega2 law g = (p - p_td) - mu (theta + theta_td) = 0 (sec. 4.2, SPEC 4)."""
    _, _, theta = leg_geometry(x, y, p)
    return (p - p_td) - mu * (theta + theta_td)


def vbla_angle(vx, vy, rho, normalised: bool = True):
    """VBLA touchdown angle (eq. 4.9): O = rho v_hat + (1 - rho)(0, -1), theta = atan2(O_x, -O_y)."""
    if normalised:
        v = ca.sqrt(vx**2 + vy**2)
        ux, uy = vx / v, vy / v
    else:
        ux, uy = vx, vy
    ox = rho * ux
    oy = rho * uy - (1 - rho)
    return ca.atan2(ox, -oy)


def _stance_symbols(n: int):
    c = ca.SX.sym("c", n * len(STANCE_CONST))
    per = [dict(zip(STANCE_CONST, ca.vertsplit(c[i * 7:(i + 1) * 7]))) for i in range(n)]
    return c, per


@dataclass(frozen=True)
class PhaseModel:
    """Symbolic and numeric dynamics of one phase with ``n_stance`` legs under one COP law.

    Attributes (CasADi Functions, all of ``(xd, za, c)``)
    -------------------------------------------------
    ode : differential right-hand side, length ``nd``
    alg : algebraic residuals, length ``na`` (empty for fixed and omega1)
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
    def nc(self) -> int:
        return self.n_stance * len(STANCE_CONST)


@lru_cache(maxsize=None)
def phase_model(cop_law: str, n_stance: int) -> PhaseModel:
    """Build (once, cached) the :class:`PhaseModel` of a COP law with 1 or 2 stance legs."""
    if cop_law not in ("fixed", "tan", "omega1", "omega2"):
        raise ValueError(f"unknown COP law {cop_law!r}")
    if n_stance not in (1, 2):
        raise ValueError(f"n_stance must be 1 or 2, got {n_stance}")
    x, y, vx, vy = (ca.SX.sym(n) for n in COM)
    c, legs = _stance_symbols(n_stance)
    extra_d, za_list, p_list = [], [], []
    for i, cst in enumerate(legs):
        if cop_law == "omega1":
            s, sdot = ca.SX.sym(f"s{i}"), ca.SX.sym(f"sdot{i}")
            extra_d += [s, sdot]
            p_list.append(cst["p_td"] + s)
        elif cop_law in ("tan", "omega2"):
            p = ca.SX.sym(f"p{i}")
            za_list.append(p)
            p_list.append(p)
        else:
            p_list.append(cst["p_td"])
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
    if cop_law == "omega1":
        for i in range(n_stance):
            ode += [extra_d[2 * i + 1], ax]  # COP acceleration equals COM acceleration

    alg = []
    for p, cst in zip(za_list, legs):
        if cop_law == "tan":
            alg.append(tan_residual(x, y, p, cst["p_td"], cst["theta_td"], cst["d"], cst["n_gamma"]))
        else:
            alg.append(omega2_residual(x, y, p, cst["p_td"], cst["theta_td"], cst["mu"]))
    alg_v = ca.vertcat(*alg) if alg else ca.SX(0, 1)

    speeds = []
    for i, (p, cst) in enumerate(zip(p_list, legs)):
        if cop_law == "fixed":
            speeds.append(ca.SX(0))
        elif cop_law == "omega1":
            speeds.append(extra_d[2 * i + 1])
        else:
            g = alg[i]
            gx, gy, gp = ca.gradient(g, x), ca.gradient(g, y), ca.gradient(g, p)
            speeds.append(-(gx * vx + gy * vy) / gp)
    ins, names = [xd, za, c], ["xd", "za", "c"]
    mk = lambda name, out: ca.Function(name, ins, [out], names, [name])
    jac = ca.jacobian(alg_v, za) if alg else ca.SX(0, 0)
    energy = (vx**2 + vy**2) / 2 + y + e_spring
    return PhaseModel(
        cop_law=cop_law, n_stance=n_stance, nd=xd.numel(), na=za.numel(),
        ode=mk("ode", ca.vertcat(*ode)), alg=mk("alg", alg_v), alg_jac=mk("alg_jac", jac),
        cop=mk("cop", ca.vertcat(*p_list)), cop_speed=mk("cop_speed", ca.vertcat(*speeds)),
        grf=mk("grf", ca.vertcat(*grf)), length=mk("length", ca.vertcat(*lengths)),
        energy=mk("energy", energy),
    )


def stance_constants(p_td: float, theta_td: float, leg_params: dict) -> list:
    """Stance-constant vector (:data:`STANCE_CONST` order) of one leg for one stance."""
    return [p_td, theta_td, leg_params["k"], leg_params["k_nl"], leg_params["d"],
            leg_params["n_gamma"], leg_params["mu"]]
