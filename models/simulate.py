"""Event-driven forward simulation of the bipedal SLIP with a moving COP (SPEC sections 2-6, 9).

:func:`simulate` starts at an apex and integrates single support (SS) and double support (DS)
phases with :func:`scipy.integrate.solve_ivp` (DOP853) and terminal events:

- SS of leg i ends at touchdown (TD) of the other leg j: y = cos(theta_td,j) with vy < 0
  (``angle``: theta_td,j = td_angle_j; ``vbla``: theta_td,j from the velocity at that instant).
  The COP of j starts at the heel, p_j(TD) = x + sin(theta_td,j).
- DS ends at lift-off (LO) of the trailing leg i: l_i = 1 while increasing.
- The apex of a step is the HIGHEST local maximum of y (vy = 0 crossing downwards) in the SS
  phase before the next TD; all maxima are recorded and the highest is picked.

The right-hand sides, COPs, forces and energies are the CasADi Functions of
:func:`slipfit.models.dynamics.phase_model` (the NLP's source).  ``tan`` and ``omega2`` stance legs
have an algebraic COP: at every right-hand-side evaluation each leg's scalar residual is solved by
Newton's method (warm-started) to |g| < 1e-13.

All quantities are non-dimensional (SPEC section 1): time in sqrt(l0/g), lengths in l0, speeds in
sqrt(g l0), forces in body weights, energy in m g l0.

Status of :func:`simulate_case` (SPEC section 9 RESULT extended for simulation): ``"simulated"``
(the gait completed the requested steps), ``"fell"`` (an event failed, see ``message``),
``"invalid_input"`` (a ValueError, see ``message``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import casadi as ca
import numpy as np

from . import integrate
from .integrate import EventSpec, PhaseIntegrator, SimulationFailure
from .case import ApexState, parse_case
from .dynamics import PhaseModel, apex_energy, phase_model
from .laws import TOUCHDOWN_LAWS, LawKind, Stance, stance_constants
from .params import ModelConfig, Params
from .schema import validate
from .status import Status
from .units import Scale

if TYPE_CHECKING:  # pandas is imported by the two methods returning a DataFrame (start-up time)
    import pandas as pd

NEWTON_TOL = 1e-13
"""Absolute tolerance on each algebraic residual |g| (in the residual's unit: rad for tan,
length for omega2)."""
NEWTON_MAXIT = 40
METHODS = ("rk", "dop853")
"""Integrators of :func:`simulate`: ``rk`` (default; chunked DOP853-tableau steps inside CasADi,
:mod:`slipfit.models.integrate`) and ``dop853`` (scipy's adaptive DOP853 with Python events)."""
METHOD_NAMES = {"rk": "RK8 (DOP853 tableau, chunked CasADi steps)", "dop853": "DOP853"}


@dataclass(frozen=True)
class PhaseFunctions:
    """CasADi Functions of one phase (COP law, number of stance legs).

    Attributes
    ----------
    pm : PhaseModel
        The symbolic model.
    newton2 : casadi.Function or None
        ``(xd, za, c) -> (za2, g2, jd2, ode2)``: two Newton steps on the diagonal algebraic
        system from ``za``, the residual ``g2`` and the diagonal Jacobian ``jd2`` at ``za2`` and
        the ODE right-hand side at ``za2``.  ``None`` for laws without algebraic states.
    aux : casadi.Function
        ``(xd, za, c) -> (length, cop, cop_speed, grf, energy, alg)``.
    """

    pm: PhaseModel
    newton2: ca.Function | None
    aux: ca.Function


@lru_cache(maxsize=None)
def phase_functions(cop_law: str, n_stance: int) -> PhaseFunctions:
    """Build (once, cached) the :class:`PhaseFunctions` of a COP law and 1 or 2 stance legs."""
    pm = phase_model(cop_law, n_stance)
    xd = ca.SX.sym("xd", pm.nd)
    za = ca.SX.sym("za", pm.na)
    c = ca.SX.sym("c", pm.nc)
    newton2 = None
    if pm.na:
        z = za
        for _ in range(2):
            g = pm.alg(xd, z, c)
            jd = ca.diag(pm.alg_jac(xd, z, c))
            z = z - g / jd
        g = pm.alg(xd, z, c)
        jd = ca.diag(pm.alg_jac(xd, z, c))
        newton2 = ca.Function("newton2", [xd, za, c], [z, g, jd, pm.ode(xd, z, c)],
                              ["xd", "za", "c"], ["za_new", "g", "jd", "ode"])
    aux = ca.Function(
        "aux", [xd, za, c],
        [pm.length(xd, za, c), pm.cop(xd, za, c), pm.cop_speed(xd, za, c), pm.grf(xd, za, c),
         pm.energy(xd, za, c), pm.alg(xd, za, c)],
        ["xd", "za", "c"], ["length", "cop", "cop_speed", "grf", "energy", "alg"])
    return PhaseFunctions(pm, newton2, aux)


@lru_cache(maxsize=None)
def touchdown_angle_function(td_law: str, normalised: bool) -> ca.Function:
    """``(vx, vy, law params) -> theta_td`` of a touchdown law (its record's ``angle``) as a
    CasADi Function (built once per law and variant)."""
    law = TOUCHDOWN_LAWS[td_law]
    vx, vy = ca.SX.sym("vx"), ca.SX.sym("vy")
    par = ca.SX.sym("par", len(law.params))
    lp = dict(zip(law.param_names, ca.vertsplit(par))) if law.params else {}
    return ca.Function("td_angle", [vx, vy, par], [law.angle(vx, vy, lp, normalised)])


def touchdown_angle(config: ModelConfig, leg_params: Mapping[str, float], vx: float, vy: float) -> float:
    """Touchdown angle (rad) of ``config``'s touchdown law for a leg landing at velocity (vx, vy)."""
    law = config.touchdown_law
    par = [leg_params[n] for n in law.param_names]
    return float(touchdown_angle_function(law.name, bool(config.vbla_normalised))(vx, vy, par))


def vbla_td_angle(vx: float, vy: float, rho: float, normalised: bool = True) -> float:
    """VBLA touchdown angle (rad) of :func:`slipfit.models.laws.vbla_angle` at velocity (vx, vy)."""
    return float(touchdown_angle_function("vbla", bool(normalised))(vx, vy, [rho]))


class PhaseEvaluator:
    """Numeric evaluation of one phase with fixed stance constants ``c``.

    Keeps the last algebraic solution as warm start and memoises the last evaluated state, so the
    ODE right-hand side and several event functions at the same state cost one Newton solve.

    Parameters
    ----------
    fns : PhaseFunctions
    c : array_like
        Stance constants of the phase's legs (``stance_constants`` of each, concatenated).
    za0 : array_like
        Initial guess of the algebraic COPs (ignored without algebraic states).
    where : str
        Text naming the step and phase, for failure messages.

    An algebraic law with a ``regularity`` (e.g. omega2's 1 + mu y / l^2, the diagonal Jacobian)
    is checked to keep it > 0 at every solve.
    """

    def __init__(self, fns: PhaseFunctions, c, za0, where: str) -> None:
        self.fns = fns
        self.c = np.asarray(c, dtype=float)
        self.na = fns.pm.na
        self.za = np.asarray(za0, dtype=float).reshape(self.na)
        law = fns.pm.law
        self.regularity = f"{law.name} singularity {law.regularity}" if law.regularity else None
        self.where = where
        self._key: bytes | None = None
        self._za_key = self.za
        self._ode_key: np.ndarray | None = None
        self._aux_key: bytes | None = None
        self._aux_val: dict[str, np.ndarray] = {}
        self.n_rhs = 0

    def _solve(self, xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Algebraic COPs and ODE right-hand side at ``xd`` (Newton to |g| < NEWTON_TOL)."""
        key = xd.tobytes()
        if key == self._key:
            return self._za_key, self._ode_key
        self.n_rhs += 1
        if not self.na:
            ode = np.asarray(self.fns.pm.ode(xd, self.za, self.c)).ravel()
            za = self.za
        else:
            za = self.za
            for _ in range(NEWTON_MAXIT // 2):
                za, g, jd, ode = (np.asarray(v).ravel() for v in self.fns.newton2(xd, za, self.c))
                if self.regularity and np.any(jd <= 0):
                    raise SimulationFailure(f"{self.regularity} = {jd.min():.3g} <= 0 {self.where}")
                if np.all(np.abs(g) < NEWTON_TOL) and np.all(np.isfinite(za)):
                    break
            else:
                raise SimulationFailure(
                    f"Newton failed on the algebraic COP law {self.where} (|g| = {np.abs(g).max():.3g} "
                    f"at y = {xd[1]:.6g})")
            self.za = za
        self._key, self._za_key, self._ode_key = key, za, ode
        return za, ode

    def rhs(self, t: float, xd: np.ndarray) -> np.ndarray:
        """ODE right-hand side for :func:`scipy.integrate.solve_ivp`."""
        return self._solve(xd)[1]

    def za_at(self, xd: np.ndarray) -> np.ndarray:
        """Algebraic COPs on the law at state ``xd``."""
        return self._solve(np.ascontiguousarray(xd, dtype=float))[0].copy()

    def aux(self, xd: np.ndarray) -> dict[str, np.ndarray]:
        """Leg lengths, COPs, COP speeds, GRF ``[Fx1, Fy1, ...]``, energy, residuals, za at ``xd``."""
        xd = np.ascontiguousarray(xd, dtype=float)
        key = xd.tobytes()
        if key == self._aux_key:
            return self._aux_val
        za = self._solve(xd)[0]
        out = self.fns.aux(xd, za, self.c)
        names = ("length", "cop", "cop_speed", "grf", "energy", "alg")
        val = {n: np.asarray(v).ravel() for n, v in zip(names, out)} | {"za": za.copy()}
        self._aux_key, self._aux_val = key, val
        return val

    def length(self, xd: np.ndarray) -> np.ndarray:
        """Leg lengths of the stance legs at ``xd``."""
        return self.aux(xd)["length"]


# --------------------------------------------------------------------------------------------
# Gait record
# --------------------------------------------------------------------------------------------

N_UNIFORM = 200
"""Uniform samples per phase added to the solver's own steps in the dense trajectories."""
LAZY_FIELDS = ("t", "com", "cop", "cop_speed", "fx", "fy", "length", "residual", "energy")
"""Attributes of :class:`Phase` computed on first use for the ``rk`` method."""


@dataclass(eq=False)  # identity: == of recorded arrays is meaningless (and would record them)
class Phase:
    """Dense trajectory of one SS or DS phase.

    Attributes
    ----------
    kind : {"SS", "DS"}
    legs : tuple of str
        Stance legs; in DS (trailing, leading).
    step : int
        Step (1-based) in progress when the phase started.
    t : ndarray, shape (N,)
        Time (non-dimensional, t = 0 at the start apex).
    com : ndarray, shape (4, N)
        x, y, vx, vy.
    cop, cop_speed, fx, fy, length : dict of leg -> ndarray (N,)
        COP position p, dp/dt, GRF of that leg on the body (body weights), leg length.
    residual : dict of leg -> ndarray (N,)
        Algebraic COP-law residual (algebraic laws; empty otherwise).
    energy : ndarray (N,)
        E of eq. 3.1.
    p_td, theta_td : dict of leg -> float
        COP at touchdown and touchdown angle of each stance leg's current stance.
    """

    kind: str
    legs: tuple[str, ...]
    step: int
    t: np.ndarray
    com: np.ndarray
    cop: dict[str, np.ndarray]
    cop_speed: dict[str, np.ndarray]
    fx: dict[str, np.ndarray]
    fy: dict[str, np.ndarray]
    length: dict[str, np.ndarray]
    residual: dict[str, np.ndarray]
    energy: np.ndarray
    p_td: dict[str, float]
    theta_td: dict[str, float]
    _sol: Any = field(default=None, repr=False)
    _ev: Any = field(default=None, repr=False)
    _dense: Any = field(default=None, repr=False)

    def __getattr__(self, name: str) -> Any:
        # the recorded samples of an ``rk`` phase are computed on first use (LAZY_FIELDS): a
        # gait that is only checked (events, apexes, periodicity) never pays for them
        if name in LAZY_FIELDS:
            fill = self.__dict__.get("_fill")
            if fill is not None:
                self.__dict__["_fill"] = None
                fill(self)
                return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def span(self) -> tuple[float, float]:
        """(start, end) time of the phase, without computing its samples."""
        s = self.__dict__.get("_span")
        return s if s is not None else (float(self.t[0]), float(self.t[-1]))

    @property
    def recorded(self) -> bool:
        """Whether the samples (``t``, ``com``, ``fy``, ...) have been computed."""
        return self.__dict__.get("_fill") is None

    def at(self, t: float) -> dict[str, Any]:
        """Everything of :meth:`PhaseEvaluator.aux` plus the state ``xd`` at time ``t`` (dense output)."""
        if self._dense is not None:
            return self._dense(float(t))
        xd = self._sol.sol(float(t))
        return self._ev.aux(xd) | {"xd": xd}

    def at_many(self, ts: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`at` at many times: ``{name: array (rows, len(ts))}`` (one call for ``rk``)."""
        if self._dense is not None and hasattr(self._dense, "many"):
            return self._dense.many(ts)
        cols = [self.at(t) for t in np.asarray(ts, dtype=float)]
        return {n: np.column_stack([np.atleast_1d(c[n]) for c in cols]) for n in cols[0]}

    def truncate(self, t_end: float) -> None:
        """Drop samples after ``t_end`` (the final apex) and end exactly there."""
        fill = self.__dict__.get("_fill")
        if fill is not None:  # not recorded yet: truncate once recorded
            def filled(ph: "Phase", fill=fill) -> None:
                fill(ph)
                ph.truncate(t_end)

            self.__dict__["_fill"] = filled
            self.__dict__["_span"] = (self.span[0], float(t_end))
            return
        self.__dict__.pop("_span", None)
        keep = self.t < t_end - 1e-14
        last = self.at(t_end)
        for name in ("cop", "cop_speed", "fx", "fy", "length", "residual"):
            d = getattr(self, name)
            for k, leg in enumerate(self.legs):
                if leg in d:
                    src = {"cop": last["cop"], "cop_speed": last["cop_speed"],
                           "fx": last["grf"][0::2], "fy": last["grf"][1::2],
                           "length": last["length"], "residual": last["alg"]}[name]
                    d[leg] = np.append(d[leg][keep], src[k])
        self.com = np.column_stack([self.com[:, keep], last["xd"][:4]])
        self.energy = np.append(self.energy[keep], last["energy"][0])
        self.t = np.append(self.t[keep], t_end)


@dataclass
class Gait:
    """Result of :func:`simulate` (non-dimensional, SPEC section 1).

    Attributes
    ----------
    config, params : ModelConfig, Params
    status : str
        ``"ok"``, or ``"fell: ..."`` naming the failed event, step and phase.
    ok : bool
    message : str
    events : list of dict
        ``{"leg", "kind": "TD"|"LO"|"APEX", "t", "p", "x", "y", "vx", "vy", "theta", "step"}``;
        ``p`` is the COP of that leg (for APEX the stance COP), ``theta`` its leg angle.
    apexes : list of ApexState
        The start apex, then one per completed step.
    phases : list of Phase
    steps : int
        Requested number of steps.
    wall_s : float
        Wall time of the simulation in s.
    n_rhs : int
        Right-hand-side evaluations (for ``rk``: 13 per Runge-Kutta step, inside CasADi).
    method : str
        Integrator (:data:`METHODS`).
    rtol, atol : float
        The integrator's tolerances (of its DOP853 error norm).
    """

    config: ModelConfig
    params: Params
    status: str
    ok: bool
    message: str
    events: list[dict[str, Any]]
    apexes: list[ApexState]
    phases: list[Phase]
    steps: int
    wall_s: float = 0.0
    n_rhs: int = 0
    method: str = "rk"
    rtol: float = 1e-11
    atol: float = 1e-12

    # -- outputs -------------------------------------------------------------------------------
    def _require(self, steps: int = 2) -> None:
        if not self.ok:
            raise RuntimeError(f"the simulated gait has no outputs: {self.status}")
        if len(self.apexes) < steps + 1:
            raise RuntimeError(f"outputs need {steps} simulated steps (one stride); this gait has "
                               f"{len(self.apexes) - 1}")

    def stride_time(self) -> float:
        """Time of the first stride (start apex to the apex two steps later)."""
        self._require()
        return self.apex_events()[2]["t"]

    def apex_events(self) -> list[dict[str, Any]]:
        """The APEX events, start apex first."""
        return [e for e in self.events if e["kind"] == "APEX"]

    def outputs(self, names: Sequence[str] | None = None) -> dict[str, Any]:
        """SPEC section 6 outputs over the first stride (non-dimensional; see :mod:`.outputs`);
        ``names``: only these (None: all).

        Raises
        ------
        RuntimeError
            If the gait fell or has fewer than two steps.
        """
        from .outputs import stride_outputs

        self._require()
        return stride_outputs(self, names)

    def outputs_si(self, scale: Scale) -> dict[str, Any]:
        """:meth:`outputs` in SI units (+ cadence in steps/min; percentages stay in %)."""
        from .outputs import outputs_to_si

        return outputs_to_si(self.outputs(), scale)

    def stance_window(self, leg: str) -> list[tuple[float, float, float]]:
        """Time segments of one stance of ``leg``: ``[(t0, t1, shift), ...]``.

        The first stance with both TD and LO in the run; otherwise (the start leg with two
        steps) the stance is wrapped over the stride: [t_TD, T] and [0, t_LO] shifted by T
        (exact for a periodic gait).  ``shift`` is added to t to get time from that TD.
        """
        self._require(1)
        ev = self.events
        for a, e in enumerate(ev):
            if e["leg"] == leg and e["kind"] == "TD":
                for f in ev[a + 1:]:
                    if f["leg"] == leg and f["kind"] == "LO":
                        return [(e["t"], f["t"], -e["t"])]
                break
        self._require()
        T = self.stride_time()
        td = [e for e in ev if e["leg"] == leg and e["kind"] == "TD" and e["t"] <= T]
        lo = [e for e in ev if e["leg"] == leg and e["kind"] == "LO" and e["t"] <= T]
        if not td or not lo:
            raise RuntimeError(f"no stance of leg {leg!r} in the simulated stride")
        return [(td[0]["t"], T, -td[0]["t"]), (0.0, lo[0]["t"], T - td[0]["t"])]

    def grf(self, leg: str) -> pd.DataFrame:
        """GRF of one stance of ``leg`` (see :meth:`stance_window`), non-dimensional.

        Columns: ``t`` (from TD), ``fx``, ``fy`` (body weights), ``power`` = Fx vx + Fy vy and
        ``power_y`` = Fy vy (m g sqrt(g l0)), ``cop`` = p - p(TD) (l0), ``cop_speed`` (sqrt(g l0)).
        """
        import pandas as pd

        if leg not in self.config.legs:
            raise ValueError(f"leg {leg!r} is not one of {self.config.legs}")
        rows = []
        for t0, t1, shift in self.stance_window(leg):
            for ph in self.phases:
                if leg not in ph.legs:
                    continue
                m = (ph.t >= t0 - 1e-12) & (ph.t <= t1 + 1e-12)
                if not m.any():
                    continue
                vx, vy = ph.com[2, m], ph.com[3, m]
                fx, fy = ph.fx[leg][m], ph.fy[leg][m]
                rows.append(pd.DataFrame({
                    "t": ph.t[m] + shift, "fx": fx, "fy": fy, "power": fx * vx + fy * vy,
                    "power_y": fy * vy, "cop": ph.cop[leg][m] - ph.p_td[leg],
                    "cop_speed": ph.cop_speed[leg][m]}))
        df = pd.concat(rows, ignore_index=True).sort_values("t", kind="stable")
        return df.drop_duplicates("t").reset_index(drop=True)

    def trajectory(self) -> pd.DataFrame:
        """The whole run: t, x, y, vx, vy, phase, stance, energy and per leg cop_/fx_/fy_<leg>."""
        import pandas as pd

        rows = []
        for ph in self.phases:
            d: dict[str, Any] = {"t": ph.t, "x": ph.com[0], "y": ph.com[1], "vx": ph.com[2],
                                 "vy": ph.com[3], "phase": ph.kind, "stance": "+".join(ph.legs),
                                 "step": ph.step, "energy": ph.energy}
            for leg in self.config.legs:
                nan = np.full(ph.t.shape, np.nan)
                d[f"cop_{leg}"] = ph.cop.get(leg, nan)
                d[f"fx_{leg}"] = ph.fx.get(leg, nan)
                d[f"fy_{leg}"] = ph.fy.get(leg, nan)
            rows.append(pd.DataFrame(d))
        return pd.concat(rows, ignore_index=True)

    def periodicity_residual(self) -> float | None:
        """max |difference| of (x - p, y, vx and the COP law's own states, e.g. omega1's COP
        progress and speed) between the start apex and the apex two steps later (``None`` with
        fewer than two steps)."""
        if not self.ok or len(self.apexes) < 3:
            return None
        a, b = self.apexes[0], self.apexes[2]
        keys = ["dx", "y", "vx"] + list(self.config.cop_law.periodic_states())
        return float(max(abs(getattr(a, k) - getattr(b, k)) for k in keys))

    def to_dict(self, scale: Scale | None = None) -> dict[str, Any]:
        """The SPEC section 9 RESULT fields a simulation fills (status ``"simulated"``/``"fell"``).

        ``events`` cover the first stride (two steps from the start apex, where t = 0, x = 0);
        ``outputs`` (and ``outputs_si`` when ``scale`` is given) are ``None`` for a fallen gait or
        fewer than two steps.
        """
        stride = self.events
        if self.ok and len(self.apexes) >= 3:
            T = self.stride_time()
            stride = [e for e in self.events if e["t"] <= T + 1e-12]
        out = {
            "status": str(Status.SIMULATED if self.ok else Status.FELL),
            "message": self.message,
            "model": self.config.to_dict(),
            "params": self.params.to_dict(),
            "apex": _apex_dict(self.apexes[0]) if self.apexes else None,
            "events": [{k: e[k] for k in ("leg", "kind", "t", "p")} for e in stride],
            "outputs": None,
            "periodicity_residual": self.periodicity_residual(),
            "apexes": [_apex_dict(a) for a in self.apexes],
            "solver": {"iterations": None, "wall_s": self.wall_s, "method": METHOD_NAMES.get(self.method, self.method),
                       "rhs_evaluations": self.n_rhs},
        }
        if self.ok and len(self.apexes) >= 3:
            out["outputs"] = self.outputs()
            if scale is not None:
                out["outputs_si"] = self.outputs_si(scale)
        elif scale is not None:
            out["outputs_si"] = None
        return out


def _apex_dict(a: ApexState) -> dict[str, Any]:
    return {"leg": a.leg, "dx": a.dx, "y": a.y, "vx": a.vx, "cop_progress": a.cop_progress,
            "cop_speed": a.cop_speed, "theta_td": a.theta_td}


# --------------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------------

@dataclass
class _Stance:
    leg: str
    p_td: float
    theta_td: float
    const: list[float]


class _Fell(Exception):
    pass


class _RKDense:
    """Dense output of an ``rk`` phase: one Runge-Kutta step from the last step start <= t."""

    def __init__(self, integ: PhaseIntegrator, T: np.ndarray, X: np.ndarray, Z: np.ndarray):
        self.integ, self.T, self.X, self.Z = integ, T, X, Z

    def __call__(self, t: float) -> dict[str, Any]:
        T = self.T
        k = int(np.clip(np.searchsorted(T, t, "right") - 1, 0, T.size - 1))
        d = self.integ.unpack(self.integ.dense(self.X[:, k], self.Z[:, k], t - T[k]))
        return {n: d[n].copy() for n in ("length", "cop", "cop_speed", "grf", "energy", "alg",
                                         "za", "xd")}

    def many(self, ts: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`__call__` at every time of ``ts`` in ONE CasADi call: ``{name: (rows, n)}``."""
        T = self.T
        ts = np.asarray(ts, dtype=float)
        k = np.clip(np.searchsorted(T, ts, "right") - 1, 0, T.size - 1)
        out = self.integ.dense_many(self.X[:, k], self.Z[:, k], ts - T[k])
        return {n: out[s] for n, s in self.integ.lay.items()}


def _event(fun, terminal: bool, direction: float):
    fun.terminal = terminal
    fun.direction = direction
    return fun


def apex_energy_vx(config: ModelConfig, params: Params, leg: str, dx: float, y: float,
                   energy: float) -> float:
    """Apex speed vx (> 0) of an apex (x - p = dx, y, vy = 0) on ``leg`` with energy ``energy``.

    Uses the phase model's energy (eq. 3.1) at zero velocity: vx = sqrt(2 (E - E(v = 0))).
    Raises ValueError if E is below the potential + spring energy at that position.
    """
    lp = params.leg(leg)
    e0 = apex_energy(dx, y, 0.0, lp["k"], lp["k_nl"])
    if not math.isfinite(energy) or energy <= e0:
        raise ValueError(f"energy = {energy!r} is not above the apex potential + spring energy "
                         f"{e0:.6g} at dx = {dx!r}, y = {y!r}")
    return math.sqrt(2 * (energy - e0))


class _Simulator:
    """One run of :func:`simulate` (see there)."""

    def __init__(self, config: ModelConfig, params: Params, rtol: float, atol: float,
                 max_time: float, method: str = "rk", check_recording: bool = True) -> None:
        self.cfg, self.par = config, params
        self.method = method
        self.check_recording = check_recording
        self._integs: list[PhaseIntegrator] = []
        k_max = max(params.get("k", leg) + abs(params.get("k_nl", leg)) for leg in config.legs)
        self._h = min(integrate.H_MAX, 0.1 / math.sqrt(max(k_max, 1.0)))
        self.law = config.cop_law
        self.td_law = config.touchdown_law
        self.rtol, self.atol, self.max_time = rtol, atol, max_time
        self.n_states = self.law.n_states
        self.alg = self.law.is_algebraic
        if self.law.data is not None:
            for leg in config.legs:
                params.leg_data(self.law.data.name, leg)  # ValueError when missing
        self.events: list[dict[str, Any]] = []
        self.apexes: list[ApexState] = []
        self.phases: list[Phase] = []
        self.n_rhs = 0

    # -- helpers -----------------------------------------------------------------------------
    def _stance(self, leg: str, p_td: float, theta_td: float) -> _Stance:
        return _Stance(leg, p_td, theta_td, stance_constants(self.law, p_td, theta_td,
                                                             self.par.leg(leg), self._data(leg)))

    def _data(self, leg: str) -> tuple[float, ...]:
        return self.par.leg_data(self.law.data.name, leg) if self.law.data is not None else ()

    def _evaluator(self, stances: list[_Stance], za0, where: str) -> PhaseEvaluator:
        fns = phase_functions(self.law.name, len(stances))
        c = np.concatenate([s.const for s in stances])
        return PhaseEvaluator(fns, c, za0, where)

    def _log(self, leg: str, kind: str, t: float, p: float, xd: np.ndarray, step: int) -> None:
        x, y, vx, vy = (float(v) for v in xd[:4])
        self.events.append({"leg": leg, "kind": kind, "t": float(t), "p": float(p), "x": x, "y": y,
                            "vx": vx, "vy": vy, "theta": math.atan2(x - p, y), "step": step})

    def _apex_state(self, st: _Stance, ev: PhaseEvaluator, xd: np.ndarray) -> ApexState:
        a = ev.aux(xd)
        p = float(a["cop"][0])
        return ApexState(st.leg, float(xd[0]) - p, float(xd[1]), float(xd[2]), p - st.p_td,
                         float(a["cop_speed"][0]), st.theta_td)

    def _run(self, ev: PhaseEvaluator, xd0: np.ndarray, t0: float, events: list):
        from scipy.integrate import solve_ivp  # the "dop853" method only (start-up time)

        try:
            sol = solve_ivp(ev.rhs, (t0, t0 + self.max_time), xd0, method="DOP853",
                            rtol=self.rtol, atol=self.atol, events=events, dense_output=True)
        finally:
            self.n_rhs += ev.n_rhs
            ev.n_rhs = 0
        if sol.status < 0:
            raise _Fell(f"integrator failure ({sol.message}) {ev.where}")
        return sol

    def _run_rk(self, kind: str, ev: PhaseEvaluator, xd0: np.ndarray, t0: float, sw: str | None,
                search_apex: bool) -> integrate.PhaseResult:
        """One phase with the chunked integrator; events in the order of the dop853 path."""
        if kind == "SS":
            mode = self.td_law.name
            q = self.td_law.event_parameter(self.par.leg(sw), self.cfg.vbla_normalised)
            evs = [EventSpec(0, True, -1), EventSpec(1, True, 1), EventSpec(2, True, -1)]
            if search_apex:
                evs.append(EventSpec(3, False, -1))
            n = 1
        else:
            mode, q, n = None, 0.0, 2
            evs = [EventSpec(1, True, 1), EventSpec(2, True, 1), EventSpec(3, True, -1)]
        integ = PhaseIntegrator(self.law.name, n, mode, bool(self.cfg.vbla_normalised), ev.c, q,
                                self.rtol, self.atol, NEWTON_TOL, ev.where)
        self._integs.append(integ)
        sol = integ.run(xd0, ev.za, t0, t0 + self.max_time, self._h, evs)
        self._h = sol.h_next
        sol.integ = integ
        return sol

    @staticmethod
    def _hint(ev: PhaseEvaluator, sol, i: int, j: int) -> None:
        """Warm-start the evaluator's algebraic COPs with the integrator's value at an event."""
        if isinstance(sol, integrate.PhaseResult) and ev.na:
            ev.za = np.array(sol.z_events[i][j], dtype=float)

    def _record_rk(self, kind: str, stances: list[_Stance], step: int,
                   sol: integrate.PhaseResult, ev: PhaseEvaluator) -> Phase:
        """The phase of an ``rk`` run.  Its samples (a uniform grid plus the solver steps, one
        dense call) are computed when first used, except under an algebraic COP law with
        ``check_recording``, where they are computed now: the law's residual on them is part of
        the check that the gait walks."""
        integ = sol.integ
        T, X, Z = sol.t, sol.y, sol.z
        alg, where = self.alg, ev.where

        def fill(ph: Phase) -> None:
            t = np.union1d(T, np.linspace(T[0], T[-1], N_UNIFORM))
            k = np.clip(np.searchsorted(T, t, "right") - 1, 0, T.size - 1)
            out = integ.dense_many(X[:, k], Z[:, k], t - T[k])
            lay = integ.lay
            if alg:
                res = out[lay["res"]]
                if not np.all(res < NEWTON_TOL):
                    raise SimulationFailure(f"Newton failed on the algebraic COP law {where} "
                                            f"(|g| = {np.nanmax(res):.3g} on the recorded trajectory)")
            rows = lambda name: out[lay[name]]
            per = lambda m: {s.leg: m[i].copy() for i, s in enumerate(stances)}
            grf = rows("grf")
            ph.__dict__.update(t=t, com=rows("xd")[:4].copy(), cop=per(rows("cop")),
                               cop_speed=per(rows("cop_speed")), fx=per(grf[0::2]), fy=per(grf[1::2]),
                               length=per(rows("length")), residual=per(rows("alg")) if alg else {},
                               energy=rows("energy")[0].copy())

        ph = Phase.__new__(Phase)
        ph.__dict__.update(kind=kind, legs=tuple(s.leg for s in stances), step=step,
                           p_td={s.leg: s.p_td for s in stances},
                           theta_td={s.leg: s.theta_td for s in stances}, _sol=None, _ev=ev,
                           _dense=_RKDense(integ, T, X, Z), _fill=fill,
                           _span=(float(T[0]), float(T[-1])))
        if alg and self.check_recording:
            ph.t  # noqa: B018 - recorded now (see the docstring)
        self.phases.append(ph)
        return ph

    def _record_phase(self, kind: str, stances: list[_Stance], step: int, sol, ev: PhaseEvaluator,
                      za0) -> Phase:
        if isinstance(sol, integrate.PhaseResult):
            return self._record_rk(kind, stances, step, sol, ev)
        t0, t1 = sol.t[0], sol.t[-1]
        t = np.union1d(sol.t, np.linspace(t0, t1, N_UNIFORM))
        xs = sol.sol(t)
        ev.za = np.asarray(za0, dtype=float).reshape(ev.na)
        n = len(stances)
        cols: dict[str, list] = {k: [] for k in ("cop", "cop_speed", "fx", "fy", "length", "alg",
                                                 "energy")}
        for k in range(t.size):
            xd = np.ascontiguousarray(xs[:, k])
            a = ev.aux(xd)
            cols["cop"].append(a["cop"]); cols["cop_speed"].append(a["cop_speed"])
            cols["fx"].append(a["grf"][0::2]); cols["fy"].append(a["grf"][1::2])
            cols["length"].append(a["length"]); cols["energy"].append(a["energy"][0])
            cols["alg"].append(a["alg"] if a["alg"].size else np.zeros(0))
        arr = {k: np.array(v) for k, v in cols.items()}
        per = lambda name: {s.leg: arr[name][:, i] for i, s in enumerate(stances)}
        ph = Phase(kind, tuple(s.leg for s in stances), step, t, xs[:4].copy(), per("cop"),
                   per("cop_speed"), per("fx"), per("fy"), per("length"),
                   per("alg") if self.alg else {}, arr["energy"],
                   {s.leg: s.p_td for s in stances}, {s.leg: s.theta_td for s in stances},
                   sol, ev)
        self.phases.append(ph)
        self.n_rhs += ev.n_rhs
        ev.n_rhs = 0
        return ph

    # -- start -------------------------------------------------------------------------------
    def start(self, apex: ApexState) -> tuple[_Stance, np.ndarray, np.ndarray]:
        cfg, par = self.cfg, self.par
        leg = apex.leg
        if leg not in cfg.legs:
            raise ValueError(f"apex.leg = {leg!r} is not one of the legs {list(cfg.legs)}")
        if apex.theta_td is not None:
            theta_td = float(apex.theta_td)
            if not 0 < theta_td < math.pi / 2:
                raise ValueError(f"apex.theta_td = {theta_td!r} is outside (0, pi/2)")
        elif not self.td_law.state_dependent:
            theta_td = float(self.td_law.angle(math.nan, math.nan, par.leg(leg), cfg.vbla_normalised))
        elif self.alg:
            raise ValueError(f"apex.theta_td is missing: the {cfg.cop} law of the start stance needs "
                             f"its touchdown angle under {cfg.touchdown.upper()} touchdown")
        else:
            theta_td = math.nan  # unknown and unused (a COP law that does not read it)
        if apex.y <= 0:
            raise ValueError(f"apex.y = {apex.y!r} must be above the ground (> 0)")
        p = -apex.dx
        theta = math.atan2(apex.dx, apex.y)
        law = self.law
        names = law.stance_constant_names()
        const = dict(zip(names, stance_constants(law, 0.0, theta_td, par.leg(leg), self._data(leg))))
        states = [float(getattr(apex, n)) for n in law.states]
        if law.kind == LawKind.FIXED:
            if apex.cop_progress != 0:
                raise ValueError(f"apex.cop_progress = {apex.cop_progress!r} must be 0 for the "
                                 f"{law.name} COP")
            s = 0.0
        elif law.is_differential:  # p = p(TD) + (the law's COP with p(TD) = 0)
            s = float(law.cop(Stance(0.0, apex.y, apex.vx, 0.0, None, const,
                                     dict(zip(law.states, states)))))
        else:
            s = float(law.progress(theta, const))
        st = self._stance(leg, p - s, theta_td)
        xd = [0.0, apex.y, apex.vx, 0.0] + states
        za = [p] if self.alg else []
        return st, np.array(xd, dtype=float), np.array(za, dtype=float)

    # -- main loop ---------------------------------------------------------------------------
    def run(self, apex: ApexState, steps: int) -> None:
        st, xd, za = self.start(apex)
        t = 0.0
        ev = self._evaluator([st], za, "at the start apex")
        self._log(st.leg, "APEX", 0.0, ev.aux(xd)["cop"][0], xd, 0)
        self.apexes.append(self._apex_state(st, ev, xd))
        step, search_apex = 1, False
        while True:
            # ---------------- single support of st.leg ----------------
            sw = self.cfg.other(st.leg)
            where = f"in single support of leg {st.leg} (step {step})"
            ev = self._evaluator([st], za, where)
            za_start = za.copy()
            y_start = float(xd[1])
            if self.method == "rk":
                sol = self._run_rk("SS", ev, xd, t, sw, search_apex)
            else:
                td_fun = self._td_event(sw)
                evs = [_event(td_fun, True, -1),
                       _event(lambda t, z: ev.length(z)[0] - 1.0, True, 1),
                       _event(lambda t, z: z[1], True, -1)]
                if search_apex:
                    evs.append(_event(lambda t, z: z[3], False, -1))
                sol = self._run(ev, xd, t, evs)
            if sol.t_events[0].size and sol.y_events[0][0][3] >= 0:
                raise _Fell(f"touchdown condition of leg {sw} met with vy = "
                            f"{sol.y_events[0][0][3]:.3g} >= 0 {where}")
            maxima = list(zip(sol.t_events[3], sol.y_events[3])) if search_apex else []
            i_apex = max(range(len(maxima)), key=lambda m: maxima[m][1][1]) if maxima else None
            apex_here = maxima[i_apex] if maxima else None
            if not sol.t_events[0].size:
                stp = step + (1 if apex_here is not None else 0)
                if sol.t_events[1].size:
                    raise _Fell(f"flight phase: stance leg {st.leg} lifted off in single support "
                                f"before leg {sw} touched down (step {stp}, t = {sol.t_events[1][0]:.6g})")
                if sol.t_events[2].size:
                    raise _Fell(f"y reached 0 in single support of leg {st.leg} (step {stp}, "
                                f"t = {sol.t_events[2][0]:.6g})")
                raise _Fell(f"no touchdown of leg {sw} in step {stp} within max_time = "
                            f"{self.max_time} (y = {y_start:.4g} at the phase start, "
                            f"{sol.y[1, -1]:.4g} at t = {sol.t[-1]:.6g})")
            if search_apex and apex_here is None:
                raise _Fell(f"no apex in single support of leg {st.leg} in step {step}: leg {sw} "
                            f"touched down at t = {sol.t_events[0][0]:.6g} before any maximum of y "
                            f"(y = {y_start:.4g} at lift-off)")
            ph = self._record_phase("SS", [st], step, sol, ev, za_start)
            if apex_here is not None:
                ta, za_ = apex_here
                za_ = np.ascontiguousarray(za_)
                self._hint(ev, sol, 3, i_apex)
                self._log(st.leg, "APEX", ta, ev.aux(za_)["cop"][0], za_, step)
                self.apexes.append(self._apex_state(st, ev, za_))
                if step == steps:
                    ph.truncate(ta)
                    return
                step += 1
            # ---------------- touchdown of sw ----------------
            t = float(sol.t_events[0][0])
            z = np.array(sol.y_events[0][0], dtype=float)
            self._hint(ev, sol, 0, 0)
            za_td = ev.za_at(z)
            th = self._td_angle(sw, z)
            new = self._stance(sw, float(z[0]) + math.sin(th), th)
            self._log(sw, "TD", t, new.p_td, z, step)
            if self.n_states:
                xd = np.concatenate([z, np.asarray(self.law.touchdown_states(self.par.leg(sw)), float)])
            else:
                xd = z
            za = np.concatenate([za_td, [new.p_td]]) if self.alg else za
            # ---------------- double support (st trailing, new leading) ----------------
            where = f"in double support {st.leg}->{sw} (step {step})"
            ev = self._evaluator([st, new], za, where)
            za_start = za.copy()
            if self.method == "rk":
                sol = self._run_rk("DS", ev, xd, t, None, False)
            else:
                evs = [_event(lambda t, z: ev.length(z)[0] - 1.0, True, 1),
                       _event(lambda t, z: ev.length(z)[1] - 1.0, True, 1),
                       _event(lambda t, z: z[1], True, -1)]
                sol = self._run(ev, xd, t, evs)
            if sol.t_events[1].size and not sol.t_events[0].size:
                raise _Fell(f"leading leg {sw} lifted off in double support before the trailing leg "
                            f"{st.leg} (step {step}, t = {sol.t_events[1][0]:.6g})")
            if sol.t_events[2].size:
                raise _Fell(f"y reached 0 in double support {st.leg}->{sw} (step {step})")
            if not sol.t_events[0].size:
                raise _Fell(f"no lift-off of leg {st.leg} in step {step} within max_time = "
                            f"{self.max_time} (y = {sol.y[1, -1]:.4g} at t = {sol.t[-1]:.6g})")
            self._record_phase("DS", [st, new], step, sol, ev, za_start)
            t = float(sol.t_events[0][0])
            z = np.array(sol.y_events[0][0], dtype=float)
            self._hint(ev, sol, 0, 0)
            a = ev.aux(z)
            self._log(st.leg, "LO", t, a["cop"][0], z, step)
            n = self.n_states
            xd = np.concatenate([z[:4], z[4 + n:4 + 2 * n]]) if n else z
            za = a["za"][1:] if self.alg else np.zeros(0)
            st = new
            search_apex = True

    # -- touchdown law -----------------------------------------------------------------------
    def _td_event(self, leg: str):
        lp, norm = self.par.leg(leg), self.cfg.vbla_normalised
        if not self.td_law.state_dependent:
            h = math.cos(self.td_law.angle(math.nan, math.nan, lp, norm))
            return lambda t, z: z[1] - h
        return lambda t, z: z[1] - math.cos(touchdown_angle(self.cfg, lp, z[2], z[3]))

    def _td_angle(self, leg: str, z: np.ndarray) -> float:
        lp = self.par.leg(leg)
        if not self.td_law.state_dependent:
            return float(self.td_law.angle(math.nan, math.nan, lp, self.cfg.vbla_normalised))
        return touchdown_angle(self.cfg, lp, float(z[2]), float(z[3]))


def simulate(config: ModelConfig, params: Params, apex: ApexState, steps: int = 2, *,
             rtol: float = 1e-11, atol: float = 1e-12, max_time: float = 50.0,
             method: str = "rk", check_recording: bool = True) -> Gait:
    """Simulate ``steps`` steps of the gait from an apex (SPEC section 3).

    Parameters
    ----------
    config : ModelConfig
        COP law, touchdown law, legs.
    params : Params
        Per-leg parameters (non-dimensional).
    apex : ApexState
        Start state on stance leg ``apex.leg``: x - p = ``dx``, ``y``, ``vx`` (vy = 0); t = 0 and
        x = 0 there.  The COP progress s = p - p(TD) is ``apex.cop_progress`` for omega1 (must be
        0 for fixed), from the law for tan and omega2; the touchdown angle of that stance is
        ``apex.theta_td`` or the leg's ``td_angle`` (required under VBLA with tan/omega2).
    steps : int
        Number of steps (apex on i -> apex on j), >= 1.
    rtol, atol : float
        Tolerances of the DOP853 error norm (both methods): every accepted step has
        err <= 1.  ``dop853``: event times are located on scipy's dense output to ~1e-12.
        ``rk``: event roots are refined on exact Runge-Kutta steps to ~1e-15.
    max_time : float
        Longest phase (non-dimensional time) before the gait is declared fallen.
    method : {"rk", "dop853"}
        ``rk`` (default): chunks of fixed-size DOP853-tableau steps, each chunk one CasADi call
        (:mod:`slipfit.models.integrate`), 10-30x faster.  ``dop853``: scipy ``solve_ivp``
        with Python event functions (the reference; an independent cross-check).
    check_recording : bool
        ``rk`` under an algebraic COP law (tan, omega2): whether the law's residual on the
        recorded trajectory (:data:`N_UNIFORM` samples per phase plus the solver's steps, each
        one Runge-Kutta step from the last accepted one) is part of ``ok`` (default; the
        verification of a solve).  False: only the integrator's own checks (every stage of every
        accepted step) decide, and the recording is computed when first used, where an
        unsolved law raises :class:`~slipfit.models.integrate.SimulationFailure` -- for initial
        guesses, which sample the trajectory at their own times (8-20 % of a solve under an
        algebraic law, measured on the built-in cases).

    Returns
    -------
    Gait
        ``status`` is ``"ok"`` or ``"fell: <which event failed, where>"``.

    Raises
    ------
    ValueError
        Bad input (steps < 1, apex inconsistent with the laws).
    """
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
        raise ValueError(f"steps = {steps!r} must be an integer >= 1")
    if not (max_time > 0):
        raise ValueError(f"max_time = {max_time!r} must be positive")
    if tuple(params.legs) != tuple(config.legs):
        raise ValueError(f"params legs {params.legs} differ from model legs {config.legs}")
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not one of {METHODS}")
    sim = _Simulator(config, params, rtol, atol, max_time, method, check_recording)
    t0 = time.perf_counter()
    status, ok, msg = "ok", True, ""
    try:
        sim.run(apex, steps)
        msg = f"simulated {steps} step(s)"
    except (_Fell, SimulationFailure) as exc:
        status, ok, msg = f"fell: {exc}", False, f"the gait fell: {exc}"
    n_rhs = sim.n_rhs + sum(i.n_rhs for i in sim._integs)
    return Gait(config, params, status, ok, msg, sim.events, sim.apexes, sim.phases, steps,
                time.perf_counter() - t0, n_rhs, method, rtol, atol)


def simulate_case(case: Mapping[str, Any], steps: int = 2) -> dict[str, Any]:
    """Simulate a SPEC section 9 CASE from its ``apex``; return a RESULT dict.

    The CASE needs ``apex`` with ``dx`` and ``y``; ``apex.vx`` is taken as given, else from
    ``apex_speed``, else from ``energy`` (vx = sqrt(2 (E - y - spring energy))).  RESULT status:
    ``"simulated"``, ``"fell"`` (``message`` names the failed event) or ``"invalid_input"``
    (``message`` is the ValueError).  ``outputs_si`` is added when the CASE has a ``subject``.
    """
    t0 = time.perf_counter()
    try:
        validate(case, "case")  # types and shapes first (one line naming the field)
        case = dict(case)
        raw_apex = case.get("apex")
        if raw_apex is None:
            raise ValueError("simulate needs an apex state: CASE.apex with dx, y and vx "
                             "(or apex_speed / energy)")
        if not isinstance(raw_apex, Mapping):
            raise ValueError(f"apex must be an object, got {raw_apex!r}")
        raw_apex = dict(raw_apex)
        if raw_apex.get("vx") is None:
            base = parse_case({k: v for k, v in case.items() if k != "apex"}, require_gait=False)
            if base.gait_quantity == "apex_speed":
                raw_apex["vx"] = base.gait_value
            elif base.gait_quantity == "energy":
                leg = raw_apex.get("leg", base.config.legs[0])
                for key in ("dx", "y"):
                    v = raw_apex.get(key)
                    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                        raise ValueError(f"apex.{key} must be a finite number, got {v!r}")
                if leg not in base.config.legs:
                    raise ValueError(f"apex.leg = {leg!r} is not one of the legs {list(base.config.legs)}")
                raw_apex["vx"] = apex_energy_vx(base.config, base.params, leg, raw_apex["dx"],
                                                raw_apex["y"], base.gait_value)
            case["apex"] = raw_apex
        parsed = parse_case(case, require_gait=False)
        gait = simulate(parsed.config, parsed.params, parsed.apex, steps)
        out = gait.to_dict(parsed.scale)
        if parsed.warnings:  # plausibility warnings of the input (slipfit.models.plausibility)
            out["input_warnings"] = [dict(w) for w in parsed.warnings]
    except ValueError as exc:
        return {"status": str(Status.INVALID_INPUT), "message": str(exc), "params": None, "apex": None,
                "events": [], "outputs": None, "periodicity_residual": None,
                "solver": {"iterations": None, "wall_s": time.perf_counter() - t0}}
    out["solver"]["wall_s"] = time.perf_counter() - t0
    return out


def event_mismatch(reference: list[dict], events: list[dict]) -> float:
    """Largest |difference| of time and COP position between ``reference`` events and the
    ``events`` of a simulation, matched in order by leg and kind (inf if one is missing)."""
    err, i = 0.0, 0
    for ref in reference:
        while i < len(events) and not (events[i]["kind"] == ref["kind"] and events[i]["leg"] == ref["leg"]):
            i += 1
        if i == len(events):
            return math.inf
        err = max(err, abs(events[i]["t"] - ref["t"]), abs(events[i]["p"] - ref["p"]))
        i += 1
    return err
