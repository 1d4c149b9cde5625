"""Fast phase integrator of :func:`slipfit.models.simulate.simulate` (``method="rk"``).

One phase (single or double support under one COP law) is integrated in CHUNKS of
:data:`CHUNK` explicit Runge-Kutta steps of equal size h, each chunk ONE call of a CasADi
``mapaccum`` Function, so the Python->CasADi overhead is paid per chunk, not per right-hand side.

Scheme
------
- Tableau: Dormand-Prince 8(5,3) (DOP853, Hairer-Norsett-Wanner, coefficients as in
  ``scipy.integrate._ivp.dop853_coefficients``), order 8, with the same embedded error norm as
  scipy's DOP853 (scale = atol + rtol max(|y|, |y_new|)).  Every ACCEPTED step satisfies the same
  criterion err <= 1 as an accepted step of scipy's adaptive DOP853 with the same rtol/atol.
- Step size: constant inside a chunk.  A chunk's steps are accepted up to the first one that
  fails (err > 1, non-finite, or unconverged algebraic COP); integration restarts there with h
  reduced by the usual 0.9 err^(-1/8) rule.  After a fully accepted chunk h grows by the same rule
  (at most x2).
- Algebraic COP laws (tan, omega2): at every stage the COP is predicted by the Runge-Kutta
  combination of the stage COP speeds (the implicit derivative -(g_x vx + g_y vy)/g_p) and then
  corrected by :data:`NEWTON_IT` unrolled Newton iterations on the law's residual; the largest
  residual |g| of all stages after the correction is returned, and a step whose residual exceeds
  the tolerance counts as failed (retried with :data:`NEWTON_IT_HI` iterations, then smaller h).
- Events: the event functions ``[TD, l_1 - 1, (l_2 - 1), y, vy]`` are evaluated at every step's
  end inside the chunk; crossings are detected with scipy's rule (up: g <= 0 <= g_new, down:
  g >= 0 >= g_new) and each root is refined by safeguarded Newton on s in [0, h], where the state at
  t_k + s is ONE Runge-Kutta step of size s from step k (not an interpolant), to |ds| ~ 1e-15.
- Dense output (Phase.at): one Runge-Kutta step of variable size from the last step start before t.

Everything symbolic comes from :func:`slipfit.models.dynamics.phase_model`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import casadi as ca
import numpy as np

from . import diskcache
from .dynamics import PhaseModel, phase_model
from .laws import BUILTIN_COP_LAWS, BUILTIN_TOUCHDOWN_LAWS, COP_LAWS, TOUCHDOWN_LAWS

CHUNK = 32
"""Steps per chunk (one CasADi call)."""
NEWTON_IT = 3
"""Unrolled Newton iterations per stage on the algebraic COP law (predictor is 5th-order-ish)."""
NEWTON_IT_HI = 8
"""Iterations of the fallback Functions used after a residual failure."""
H_MAX = 0.1
"""Largest step (non-dimensional time)."""

# ---------------------------------------------------------------------------------------------
# DOP853 tableau (Hairer, Norsett, Wanner; scipy.integrate._ivp.dop853_coefficients, BSD)
# ---------------------------------------------------------------------------------------------
N_STAGES = 12
_C = np.array([0.0,
               0.526001519587677318785587544488e-01,
               0.789002279381515978178381316732e-01,
               0.118350341907227396726757197510,
               0.281649658092772603273242802490,
               0.333333333333333333333333333333,
               0.25,
               0.307692307692307692307692307692,
               0.651282051282051282051282051282,
               0.6,
               0.857142857142857142857142857142,
               1.0])
_A = np.zeros((N_STAGES + 1, N_STAGES))
_A[1, 0] = 5.26001519587677318785587544488e-2
_A[2, 0] = 1.97250569845378994544595329183e-2
_A[2, 1] = 5.91751709536136983633785987549e-2
_A[3, 0] = 2.95875854768068491816892993775e-2
_A[3, 2] = 8.87627564304205475450678981324e-2
_A[4, 0] = 2.41365134159266685502369798665e-1
_A[4, 2] = -8.84549479328286085344864962717e-1
_A[4, 3] = 9.24834003261792003115737966543e-1
_A[5, 0] = 3.7037037037037037037037037037e-2
_A[5, 3] = 1.70828608729473871279604482173e-1
_A[5, 4] = 1.25467687566822425016691814123e-1
_A[6, 0] = 3.7109375e-2
_A[6, 3] = 1.70252211019544039314978060272e-1
_A[6, 4] = 6.02165389804559606850219397283e-2
_A[6, 5] = -1.7578125e-2
_A[7, 0] = 3.70920001185047927108779319836e-2
_A[7, 3] = 1.70383925712239993810214054705e-1
_A[7, 4] = 1.07262030446373284651809199168e-1
_A[7, 5] = -1.53194377486244017527936158236e-2
_A[7, 6] = 8.27378916381402288758473766002e-3
_A[8, 0] = 6.24110958716075717114429577812e-1
_A[8, 3] = -3.36089262944694129406857109825
_A[8, 4] = -8.68219346841726006818189891453e-1
_A[8, 5] = 2.75920996994467083049415600797e1
_A[8, 6] = 2.01540675504778934086186788979e1
_A[8, 7] = -4.34898841810699588477366255144e1
_A[9, 0] = 4.77662536438264365890433908527e-1
_A[9, 3] = -2.48811461997166764192642586468
_A[9, 4] = -5.90290826836842996371446475743e-1
_A[9, 5] = 2.12300514481811942347288949897e1
_A[9, 6] = 1.52792336328824235832596922938e1
_A[9, 7] = -3.32882109689848629194453265587e1
_A[9, 8] = -2.03312017085086261358222928593e-2
_A[10, 0] = -9.3714243008598732571704021658e-1
_A[10, 3] = 5.18637242884406370830023853209
_A[10, 4] = 1.09143734899672957818500254654
_A[10, 5] = -8.14978701074692612513997267357
_A[10, 6] = -1.85200656599969598641566180701e1
_A[10, 7] = 2.27394870993505042818970056734e1
_A[10, 8] = 2.49360555267965238987089396762
_A[10, 9] = -3.0467644718982195003823669022
_A[11, 0] = 2.27331014751653820792359768449
_A[11, 3] = -1.05344954667372501984066689879e1
_A[11, 4] = -2.00087205822486249909675718444
_A[11, 5] = -1.79589318631187989172765950534e1
_A[11, 6] = 2.79488845294199600508499808837e1
_A[11, 7] = -2.85899827713502369474065508674
_A[11, 8] = -8.87285693353062954433549289258
_A[11, 9] = 1.23605671757943030647266201528e1
_A[11, 10] = 6.43392746015763530355970484046e-1
_A[12, 0] = 5.42937341165687622380535766363e-2
_A[12, 5] = 4.45031289275240888144113950566
_A[12, 6] = 1.89151789931450038304281599044
_A[12, 7] = -5.8012039600105847814672114227
_A[12, 8] = 3.1116436695781989440891606237e-1
_A[12, 9] = -1.52160949662516078556178806805e-1
_A[12, 10] = 2.01365400804030348374776537501e-1
_A[12, 11] = 4.47106157277725905176885569043e-2
_B = _A[N_STAGES, :N_STAGES].copy()
_E3 = np.zeros(N_STAGES + 1)
_E3[:-1] = _B
_E3[0] -= 0.244094488188976377952755905512
_E3[8] -= 0.733846688281611857341361741547
_E3[11] -= 0.220588235294117647058823529412e-1
_E5 = np.zeros(N_STAGES + 1)
_E5[0] = 0.1312004499419488073250102996e-1
_E5[5] = -0.1225156446376204440720569753e+1
_E5[6] = -0.4957589496572501915214079952
_E5[7] = 0.1664377182454986536961530415e+1
_E5[8] = -0.3503288487499736816886487290
_E5[9] = 0.3341791187130174790297318841
_E5[10] = 0.8192320648511571246570742613e-1
_E5[11] = -0.2235530786388629525884427845e-1

# Touchdown event of a phase: the touchdown law's ``event(y, vx, vy, q, normalised)`` with its
# ``event_parameter`` q (angle: y - cos theta_td; vbla: y - cos(vbla_angle(vx, vy, rho))); a
# phase without a touchdown event (double support) uses y - q.


@dataclass(frozen=True)
class RKFunctions:
    """CasADi Functions of one phase for the chunked integrator (all numeric calls).

    ``par = [c (stance constants), q (touchdown-event parameter), h, rtol, atol]``.

    chunk : (x0, z0, par) -> (nd + na + ni) x CHUNK matrix: per step the end state, end COPs and
        ``info = [err, res, jd_min, ev...]``.
    dense : (x, z, par, s) -> column ``[x(s), z(s), ev, ev_dot, length, cop, cop_speed, grf,
        energy, alg, res, jd_min]`` after one step of size s (s = 0 returns x itself).
    """

    cop_law: str
    n_stance: int
    nd: int
    na: int
    ne: int
    nc: int
    chunk: ca.Function
    dense: ca.Function
    dense_map: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def ni(self) -> int:
        return 3 + self.ne

    def dense_n(self, n: int) -> ca.Function:
        """``dense`` mapped over ``n`` columns (cached)."""
        f = self.dense_map.get(n)
        if f is None:
            f = self.dense_map[n] = self.dense.map(n)
        return f


def _cse(exprs: list) -> list:
    """Common-subexpression elimination (the inlined law, Jacobian and COP speed share terms)."""
    try:
        return list(ca.cse(exprs))
    except (AttributeError, NotImplementedError, RuntimeError):  # CasADi < 3.6
        return exprs


@dataclass(frozen=True)
class _StepSymbols:
    """The symbolic Runge-Kutta step and event functions of one phase (see :func:`_step_symbols`)."""

    nd: int
    na: int
    nc: int
    xs: ca.SX
    zs: ca.SX
    cs: ca.SX
    qs: ca.SX
    ne: int
    ev_fun: ca.Function
    #: ``(x, z, c, h) -> (x_new, z_new, err, res, jd_min)`` as SX expressions
    rk_step: Callable[..., tuple]
    hs: ca.SX
    rtol: ca.SX
    atol: ca.SX
    pm: PhaseModel


def _step_symbols(cop_law: str, n_stance: int, td_law: str | None, normalised: bool,
                  newton_it: int) -> _StepSymbols:
    """Symbols, event functions and the DOP853 step of a phase (``td_law`` None: no touchdown
    event), shared by :func:`rk_functions` and :func:`rk_sensitivity`."""
    if td_law is not None and td_law not in TOUCHDOWN_LAWS:
        raise ValueError(f"unknown touchdown law {td_law!r}")
    pm = phase_model(cop_law, n_stance)
    nd, na, nc = pm.nd, pm.na, pm.nc
    xs, zs, cs = ca.SX.sym("x", nd), ca.SX.sym("z", na), ca.SX.sym("c", nc)
    qs = ca.SX.sym("q")

    # event functions and their time derivative along the DAE
    x_, y_, vx_, vy_ = xs[0], xs[1], xs[2], xs[3]
    if td_law is None:
        td = y_ - qs
    else:
        td = TOUCHDOWN_LAWS[td_law].event(y_, vx_, vy_, qs, normalised)
    ev = ca.vertcat(td, pm.length(xs, zs, cs) - 1, y_, vy_)
    ode_s = pm.ode(xs, zs, cs)
    evdot = ca.jtimes(ev, xs, ode_s)
    if na:
        evdot = evdot + ca.jtimes(ev, zs, pm.cop_speed(xs, zs, cs))
    ne = ev.numel()
    ev_fun = ca.Function("ev", [xs, zs, cs, qs], [ev, evdot])

    # algebraic solve (unrolled Newton) and the right-hand side at a predicted COP
    def f(x, zg, c):
        if not na:
            return pm.ode(x, zg, c), ca.SX(0, 1), zg, ca.SX(0), ca.SX(1)
        z = zg
        for _ in range(newton_it):
            g = pm.alg(x, z, c)
            jd = ca.diag(pm.alg_jac(x, z, c))
            z = z - g / jd
        g = pm.alg(x, z, c)
        jd = ca.diag(pm.alg_jac(x, z, c))
        res = ca.mmax(ca.fabs(g))
        return pm.ode(x, z, c), pm.cop_speed(x, z, c), z, res, ca.mmin(jd)

    hs, rtol, atol = ca.SX.sym("h"), ca.SX.sym("rtol"), ca.SX.sym("atol")

    def rk_step(x, z, c, h):
        K, Zd = [], []
        k0, zd0, z0, res, jdm = f(x, z, c)
        K.append(k0); Zd.append(zd0)
        for i in range(1, N_STAGES):
            xi = x + h * sum(float(_A[i, j]) * K[j] for j in range(i) if _A[i, j] != 0)
            zi = z0 + h * sum(float(_A[i, j]) * Zd[j] for j in range(i) if _A[i, j] != 0) if na else z0
            ki, zdi, _, ri, ji = f(xi, zi, c)
            K.append(ki); Zd.append(zdi)
            res, jdm = ca.fmax(res, ri), ca.fmin(jdm, ji)
        x_new = x + h * sum(float(_B[j]) * K[j] for j in range(N_STAGES) if _B[j] != 0)
        zg = z0 + h * sum(float(_B[j]) * Zd[j] for j in range(N_STAGES) if _B[j] != 0) if na else z0
        kn, _, z_new, rn, jn = f(x_new, zg, c)
        res, jdm = ca.fmax(res, rn), ca.fmin(jdm, jn)
        K.append(kn)
        scale = atol + ca.fmax(ca.fabs(x), ca.fabs(x_new)) * rtol
        e5 = sum(float(_E5[j]) * K[j] for j in range(N_STAGES + 1) if _E5[j] != 0) / scale
        e3 = sum(float(_E3[j]) * K[j] for j in range(N_STAGES + 1) if _E3[j] != 0) / scale
        n5, n3 = ca.sumsqr(e5), ca.sumsqr(e3)
        den = n5 + 0.01 * n3
        err = ca.if_else(den > 0, ca.fabs(h) * n5 / ca.sqrt(den * nd + 1e-300), 0)
        return x_new, z_new, err, res, jdm

    return _StepSymbols(nd, na, nc, xs, zs, cs, qs, ne, ev_fun, rk_step, hs, rtol, atol, pm)


#: Version of the stored phase Functions' format (part of their cache key).
CACHE_FORMAT = 1


def _storable(cop_law: str, td_law: str | None) -> bool:
    """Whether the phase Functions of these laws may be stored on disk: the laws are the very
    records slipfit ships (a user's law, or one registered under a built-in's name, is not: the
    key names the laws, not their equations)."""
    builtin = BUILTIN_COP_LAWS.get(cop_law)
    return (builtin is not None and COP_LAWS.get(cop_law) is builtin
            and (td_law is None or (BUILTIN_TOUCHDOWN_LAWS.get(td_law) is not None
                                    and TOUCHDOWN_LAWS.get(td_law) is BUILTIN_TOUCHDOWN_LAWS[td_law])))


@lru_cache(maxsize=None)
def rk_functions(cop_law: str, n_stance: int, td_law: str | None, normalised: bool = True,
                 newton_it: int = NEWTON_IT, chunk: int = CHUNK) -> RKFunctions:
    """The :class:`RKFunctions` of a phase (``td_law`` None: no touchdown event, e.g. double
    support): once per process, and for slipfit's own laws read from the ``sim/`` entries of
    the disk cache (:mod:`slipfit.models.diskcache`) when a process has built them before
    (deriving them takes 0.05-0.15 s, reading them 0.005-0.01 s)."""
    if td_law is not None and td_law not in TOUCHDOWN_LAWS:
        raise ValueError(f"unknown touchdown law {td_law!r}")
    args = (cop_law, n_stance, td_law, bool(normalised), int(newton_it), int(chunk))
    if not _storable(cop_law, td_law):
        return _build_rk_functions(*args)
    built: list[RKFunctions] = []

    def build() -> tuple[list[ca.Function], dict[str, int]]:
        f = _build_rk_functions(*args)
        built.append(f)
        return [f.chunk, f.dense], {"nd": f.nd, "na": f.na, "ne": f.ne, "nc": f.nc}

    key = {"kind": "rk_functions", "format": CACHE_FORMAT, "casadi": ca.__version__,
           "source": diskcache.source_fingerprint("models"), "cop_law": cop_law,
           "n_stance": n_stance, "td_law": td_law, "normalised": bool(normalised),
           "newton_it": int(newton_it), "chunk": int(chunk)}
    functions, meta = diskcache.cached_functions("sim", key, build)
    if built:
        return built[0]
    try:
        chunk_f, dense = functions
        return RKFunctions(cop_law, n_stance, int(meta["nd"]), int(meta["na"]), int(meta["ne"]),
                           int(meta["nc"]), chunk_f, dense)
    except (ValueError, KeyError, TypeError):  # an entry that does not fit: derive them
        return _build_rk_functions(*args)


def _build_rk_functions(cop_law: str, n_stance: int, td_law: str | None, normalised: bool,
                        newton_it: int, chunk: int) -> RKFunctions:
    """Derive the :class:`RKFunctions` of a phase (see :func:`rk_functions`)."""
    sy = _step_symbols(cop_law, n_stance, td_law, normalised, newton_it)
    nd, na, nc, ne, pm = sy.nd, sy.na, sy.nc, sy.ne, sy.pm
    xs, zs, cs, qs, ev_fun = sy.xs, sy.zs, sy.cs, sy.qs, sy.ev_fun
    rk_step, hs, rtol, atol = sy.rk_step, sy.hs, sy.rtol, sy.atol
    par = ca.vertcat(cs, qs, hs, rtol, atol)
    x_new, z_new, err, res, jdm = rk_step(xs, zs, cs, hs)
    e_new, _ = ev_fun(x_new, z_new, cs, qs)
    info = ca.vertcat(err, res, jdm, e_new)
    step = ca.Function("rk_step", [xs, zs, par], _cse([x_new, z_new, info]))

    # chunk: mapaccum of `chunk` steps, one output matrix
    X0, Z0, P = ca.MX.sym("x0", nd), ca.MX.sym("z0", na), ca.MX.sym("par", par.numel())
    acc = step.mapaccum("rk_acc", chunk, 2)
    Xs, Zs, Is = acc(X0, Z0, ca.repmat(P, 1, chunk))
    chunk_f = ca.Function("rk_chunk", [X0, Z0, P], [ca.vertcat(Xs, Zs, Is)])

    # dense: one step of variable size s from (x, z), plus everything the Phase records
    ss = ca.SX.sym("s")
    xd_s, zd_s, _, res_s, jd_s = rk_step(xs, zs, cs, ss)
    e_s, ed_s = ev_fun(xd_s, zd_s, cs, qs)
    aux = [pm.length(xd_s, zd_s, cs), pm.cop(xd_s, zd_s, cs), pm.cop_speed(xd_s, zd_s, cs),
           pm.grf(xd_s, zd_s, cs), pm.energy(xd_s, zd_s, cs), pm.alg(xd_s, zd_s, cs)]
    dense = ca.Function("rk_dense", [xs, zs, par, ss],
                        _cse([ca.vertcat(xd_s, zd_s, e_s, ed_s, *aux, res_s, jd_s)]))
    return RKFunctions(cop_law, n_stance, nd, na, ne, nc, chunk_f, dense)


@dataclass(frozen=True)
class RKSensitivity:
    """Derivatives of one Runge-Kutta step of a phase (the step of :func:`rk_functions`, same
    tableau and algebraic correction), for the variational return map
    (:func:`slipfit.models.stability.return_map_jacobian_variational`).

    ``step : (x, z, par, s) -> column`` (``par`` as :class:`RKFunctions`; its h, rtol and atol
    do not enter): the end state x(s) after one step of size s, the Jacobians F_x (nd x nd),
    F_c (nd x nc) and F_s (nd) of x(s) with respect to the start state, the stance constants
    and the step size, then the event functions at x(s) and their Jacobians with respect to the
    end state (ne x nd) and the constants (ne x nc); matrices column-major (:attr:`layout`).

    ``tangent : (V, x, z, par, s, dC) -> F_x V + F_c dC`` (V: nd x m, dC: nc x m), the same
    derivative as forward directional derivatives (m directions, cheaper than the Jacobians);
    :meth:`propagate` chains it over a phase's steps in one call.
    """

    nd: int
    nc: int
    ne: int
    m: int
    step: ca.Function
    tangent: ca.Function
    acc_map: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def layout(self) -> dict[str, tuple[slice, tuple[int, int]]]:
        """Row slice and matrix shape of each block of the ``step`` column."""
        nd, nc, ne = self.nd, self.nc, self.ne
        out, k = {}, 0
        for name, shape in (("x", (nd, 1)), ("Fx", (nd, nd)), ("Fc", (nd, nc)), ("Fs", (nd, 1)),
                            ("ev", (ne, 1)), ("ev_x", (ne, nd)), ("ev_c", (ne, nc))):
            n = shape[0] * shape[1]
            out[name] = (slice(k, k + n), shape)
            k += n
        return out

    def at(self, x: np.ndarray, z: np.ndarray, par: np.ndarray, s: float) -> dict[str, np.ndarray]:
        """``step`` at one start (x, z) and size s: ``{block: matrix}``."""
        col = np.asarray(self.step.call([x, z, par, float(s)])[0]).ravel()
        return {name: col[sl].reshape(shape[1], shape[0]).T
                for name, (sl, shape) in self.layout.items()}

    def propagate(self, V: np.ndarray, X: np.ndarray, Z: np.ndarray, par: np.ndarray,
                  S: np.ndarray, dC: np.ndarray) -> np.ndarray:
        """V after the steps from the columns of X (and Z) of sizes S: ``tangent`` chained in
        one CasADi call (padded with steps of size 0, which leave V unchanged)."""
        n = S.size
        if n == 0:
            return V
        N, X, Z, S = _pad_columns(X, Z, S, 16)
        f = self.acc_map.get(N)
        if f is None:
            f = self.acc_map[N] = self.tangent.mapaccum("rk_tangent_acc", N)
        out = f.call([V, X, Z, np.tile(par.reshape(-1, 1), (1, N)), S.reshape(1, -1),
                      np.tile(dC, (1, N))])[0]
        return np.asarray(out)[:, -self.m:]


@lru_cache(maxsize=None)
def rk_sensitivity(cop_law: str, n_stance: int, td_law: str | None, normalised: bool = True,
                   m: int = 2) -> RKSensitivity:
    """Build (once, cached) the :class:`RKSensitivity` of a phase (keys of :func:`rk_functions`
    with its default Newton iterations; ``m`` tangent directions)."""
    sy = _step_symbols(cop_law, n_stance, td_law, normalised, NEWTON_IT)
    xs, zs, cs, qs = sy.xs, sy.zs, sy.cs, sy.qs
    ss = ca.SX.sym("s")
    par = ca.vertcat(cs, qs, sy.hs, sy.rtol, sy.atol)
    x_new, z_new, _, _, _ = sy.rk_step(xs, zs, cs, ss)
    xe = ca.SX.sym("xe", sy.nd)
    ev_e, _ = sy.ev_fun(xe, z_new, cs, qs)
    ev_x = ca.substitute(ca.jacobian(ev_e, xe), xe, x_new)
    ev_c = ca.substitute(ca.jacobian(ev_e, cs), xe, x_new)  # at fixed end state
    ev = ca.substitute(ev_e, xe, x_new)
    cols = [x_new, ca.vec(ca.jacobian(x_new, xs)), ca.vec(ca.jacobian(x_new, cs)),
            ca.jacobian(x_new, ss), ev, ca.vec(ev_x), ca.vec(ev_c)]
    step = ca.Function("rk_sens", [xs, zs, par, ss], _cse([ca.vertcat(*cols)]))
    V, dC = ca.SX.sym("V", sy.nd, m), ca.SX.sym("dC", sy.nc, m)
    V_new = ca.jtimes(x_new, ca.vertcat(xs, cs), ca.vertcat(V, dC))
    tangent = ca.Function("rk_tangent", [V, xs, zs, par, ss, dC], _cse([V_new]))
    return RKSensitivity(sy.nd, sy.nc, sy.ne, m, step, tangent)


# ---------------------------------------------------------------------------------------------
# Unpacking dense output
# ---------------------------------------------------------------------------------------------

def dense_layout(fns: RKFunctions) -> dict[str, slice]:
    """Row slices of the ``dense`` output column."""
    n, nd, na, ne = fns.n_stance, fns.nd, fns.na, fns.ne
    sizes = [("xd", nd), ("za", na), ("ev", ne), ("evdot", ne), ("length", n), ("cop", n),
             ("cop_speed", n), ("grf", 2 * n), ("energy", 1), ("alg", na), ("res", 1), ("jd", 1)]
    out, k = {}, 0
    for name, m in sizes:
        out[name] = slice(k, k + m)
        k += m
    return out


# ---------------------------------------------------------------------------------------------
# Phase integration
# ---------------------------------------------------------------------------------------------

class SimulationFailure(Exception):
    """Raised inside a phase when the gait cannot continue (Newton failure, omega2 singularity)."""


PhaseFailure = SimulationFailure


@dataclass
class EventSpec:
    row: int
    terminal: bool
    direction: int


@dataclass
class PhaseResult:
    """scipy-``OdeResult``-like record of one phase.

    ``t`` (N,), ``y`` (nd, N), ``z`` (na, N): accepted step points, the last one the terminal
    event (or the time bound); ``h`` (N - 1,) the step sizes; ``t_events``/``y_events``/
    ``z_events`` per :class:`EventSpec` (like scipy: roots up to and including the first terminal
    one); ``status`` 1 (terminal event) or 0 (time bound reached).
    """

    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    t_events: list
    y_events: list
    z_events: list
    status: int
    h_next: float
    n_rhs: int
    n_calls: int


def _crossings(g0: np.ndarray, g1: np.ndarray, direction: int) -> np.ndarray:
    up = (g0 <= 0) & (g1 >= 0)
    down = (g0 >= 0) & (g1 <= 0)
    if direction > 0:
        return up
    if direction < 0:
        return down
    return up | down


class PhaseIntegrator:
    """Integrate one phase with :class:`RKFunctions` (see the module docstring).

    Parameters
    ----------
    cop_law, n_stance, td_law, normalised : build keys of :func:`rk_functions`
    c : stance constants; q : touchdown-event parameter
    rtol, atol : error-norm tolerances (as scipy DOP853)
    newton_tol : tolerance on the algebraic residual |g|
    where : text for messages

    An algebraic law with a ``regularity`` raises on its singularity (min diagonal Jacobian <= 0).
    """

    def __init__(self, cop_law: str, n_stance: int, td_law: str | None, normalised: bool, c,
                 q: float, rtol: float, atol: float, newton_tol: float, where: str) -> None:
        self.key = (cop_law, n_stance, td_law, normalised)
        self.fns = rk_functions(cop_law, n_stance, td_law, normalised)
        self.lay = dense_layout(self.fns)
        self.c = np.asarray(c, dtype=float)
        self.q = float(q)
        self.rtol, self.atol = float(rtol), float(atol)
        self.newton_tol = newton_tol
        law = COP_LAWS[cop_law]
        self.regularity = f"{law.name} singularity {law.regularity}" if law.regularity else None
        self.where = where
        self.n_rhs = 0
        self.n_calls = 0

    def par(self, h: float) -> np.ndarray:
        return np.concatenate([self.c, [self.q, h, self.rtol, self.atol]])

    # -- single variable-size step -------------------------------------------------------------
    def dense(self, x, z, s: float) -> np.ndarray:
        self.n_calls += 1
        self.n_rhs += 13
        return np.asarray(self.fns.dense.call([x, z, self.par(0.0), float(s)])[0]).ravel()

    def dense_many(self, X: np.ndarray, Z: np.ndarray, S: np.ndarray) -> np.ndarray:
        """``dense`` at columns (X[:, i], Z[:, i], S[i]); returns the output matrix (rows x n)."""
        n = S.size
        m, X, Z, S = _pad_columns(X, Z, S, 64)
        self.n_calls += 1
        self.n_rhs += 13 * n
        out = self.fns.dense_n(m).call([X, Z, self.par(0.0), S.reshape(1, -1)])[0]
        return np.asarray(out)[:, :n]

    def unpack(self, col: np.ndarray) -> dict[str, np.ndarray]:
        return {k: col[s] for k, s in self.lay.items()}

    def check_alg(self, col: np.ndarray, y: float) -> None:
        """Raise like PhaseEvaluator on an unsolved or singular algebraic law."""
        if not self.fns.na:
            return
        jd = col[self.lay["jd"]][0]
        if self.regularity and not jd > 0:
            raise PhaseFailure(f"{self.regularity} = {jd:.3g} <= 0 {self.where}")
        res = col[self.lay["res"]][0]
        if not res < self.newton_tol:
            raise PhaseFailure(f"Newton failed on the algebraic COP law {self.where} "
                               f"(|g| = {res:.3g} at y = {y:.6g})")

    # -- root refinement -------------------------------------------------------------------------
    def _root(self, x, z, h: float, row: int, g0: float, g1: float) -> tuple[float, np.ndarray]:
        """Root s in [0, h] of event ``row`` along one step from (x, z); returns (s, dense col)."""
        lay = self.lay
        a, b, ga, gb = 0.0, h, g0, g1
        if ga == 0:
            return 0.0, self.dense(x, z, 0.0)
        s = a - ga * (b - a) / (gb - ga) if gb != ga else 0.5 * (a + b)
        col = None
        for _ in range(60):
            col = self.dense(x, z, s)
            g = col[lay["ev"]][row]
            if g == 0:
                return s, col
            if (g > 0) == (ga > 0):
                a, ga = s, g
            else:
                b, gb = s, g
            gd = col[lay["evdot"]][row]
            sn = s - g / gd if gd != 0 and np.isfinite(gd) else math.nan
            if not (a < sn < b):
                sn = 0.5 * (a + b)
            if abs(sn - s) <= 2e-16 * max(1.0, abs(s)) or b - a <= 4e-16 * max(1.0, h):
                s = sn
                break
            s = sn
        return s, self.dense(x, z, s)

    # -- the phase -------------------------------------------------------------------------------
    def run(self, x0, z0, t0: float, t_bound: float, h: float,
            events: list[EventSpec]) -> PhaseResult:
        fns, lay = self.fns, self.lay
        nd, na = fns.nd, fns.na
        x = np.asarray(x0, dtype=float).copy()
        col = self.dense(x, np.asarray(z0, dtype=float), 0.0)  # cleans z on the law, events at t0
        self.check_alg(col, x[1])
        z = col[lay["za"]].copy()
        g_prev = col[lay["ev"]].copy()
        T, X, Z = [t0], [x.copy()], [z.copy()]
        t_ev = [[] for _ in events]
        y_ev = [[] for _ in events]
        z_ev = [[] for _ in events]
        rows = np.array([e.row for e in events])
        dirs = [e.direction for e in events]
        term = np.array([e.terminal for e in events])
        h = min(max(h, 1e-6), H_MAX)
        hi_newton, n_res_fail = False, 0
        t = t0
        chunk = fns.chunk
        while True:
            left = t_bound - t
            n_valid = CHUNK
            final = left <= CHUNK * h * (1 + 1e-12)
            if final:
                n_valid = max(1, int(math.ceil(left / h - 1e-9)))
                h = left / n_valid
            self.n_calls += 1
            self.n_rhs += 13 * CHUNK
            out = np.asarray(chunk.call([x, z, self.par(h)])[0])
            Xc, Zc, Ic = out[:nd], out[nd:nd + na], out[nd + na:]
            err, res, jd, evc = Ic[0], Ic[1], Ic[2], Ic[3:]
            bad = ~np.isfinite(err) | (err > 1) | ~np.all(np.isfinite(Xc), axis=0)
            sing = np.zeros(CHUNK, dtype=bool)
            if na:
                bad |= ~(res < self.newton_tol)
                if self.regularity:
                    sing = ~(jd > 0)
            stop = bad | sing
            stop[n_valid:] = True
            kb = int(np.argmax(stop)) if stop.any() else CHUNK  # steps [0, kb) accepted
            # event crossings on accepted steps
            G = np.column_stack([g_prev[:, None], evc[:, :kb]])[rows]  # (nev, kb + 1)
            cross = np.zeros((len(events), kb), dtype=bool)
            for i, d in enumerate(dirs):
                cross[i] = _crossings(G[i, :-1], G[i, 1:], d)
            term_steps = np.flatnonzero((cross & term[:, None]).any(axis=0))
            k_stop = int(term_steps[0]) if term_steps.size else kb
            if not term_steps.size and kb < n_valid and sing[kb]:
                raise PhaseFailure(f"{self.regularity} = {jd[kb]:.3g} <= 0 {self.where}")
            # record accepted steps up to k_stop (exclusive of the terminal step)
            steps_x = [x] + [Xc[:, k] for k in range(kb)]
            steps_z = [z] + [Zc[:, k] for k in range(kb)]
            found = []  # (t, event index, xd, za)
            last = min(k_stop, kb - 1) if term_steps.size else kb - 1
            for k in range(0, last + 1):
                for i in np.flatnonzero(cross[:, k]):
                    s, dc = self._root(steps_x[k], steps_z[k], h, int(rows[i]), G[i, k], G[i, k + 1])
                    found.append((t + k * h + s, int(i), dc[lay["xd"]].copy(), dc[lay["za"]].copy(), k, s))
            if term_steps.size:
                k = k_stop
                found.sort(key=lambda e: e[0])
                cut = next(j for j, e in enumerate(found) if term[e[1]] and e[4] == k)
                found = found[:cut + 1]
                for (te, i, xe, ze, _, _) in found:
                    t_ev[i].append(te); y_ev[i].append(xe); z_ev[i].append(ze)
                for j in range(k):
                    T.append(t + (j + 1) * h); X.append(Xc[:, j]); Z.append(Zc[:, j])
                te, _, xe, ze, _, _ = found[-1]
                if te > T[-1]:
                    T.append(te); X.append(xe); Z.append(ze)
                else:
                    X[-1], Z[-1] = xe, ze
                return self._result(T, X, Z, t_ev, y_ev, z_ev, 1, h)
            for (te, i, xe, ze, _, _) in found:
                t_ev[i].append(te); y_ev[i].append(xe); z_ev[i].append(ze)
            for j in range(kb):
                T.append(t + (j + 1) * h); X.append(Xc[:, j]); Z.append(Zc[:, j])
            if kb:
                t, x, z = T[-1], Xc[:, kb - 1].copy(), Zc[:, kb - 1].copy()
                g_prev = evc[:, kb - 1].copy()
            if kb >= n_valid:  # everything to t_bound accepted
                if final:
                    return self._result(T, X, Z, t_ev, y_ev, z_ev, 0, h)
                emax = float(np.max(err[:kb]))
                fac = 2.0 if emax <= 0 else min(2.0, max(1.0, 0.9 * emax ** (-1 / 8)))
                h = min(h * fac, H_MAX)
                continue
            # step kb failed
            e = err[kb]
            if na and not (res[kb] < self.newton_tol) and np.isfinite(e) and e <= 1:
                n_res_fail += 1
                if not hi_newton:
                    hi_newton = True
                    chunk = rk_functions(*self.key, newton_it=NEWTON_IT_HI).chunk
                    continue
                if n_res_fail > 6:
                    raise PhaseFailure(f"Newton failed on the algebraic COP law {self.where} "
                                       f"(|g| = {res[kb]:.3g} at y = {x[1]:.6g})")
                h *= 0.25
            elif np.isfinite(e) and e > 1:
                h *= max(0.2, 0.9 * e ** (-1 / 8))
            else:
                h *= 0.25
            if h < 1e-10:
                raise PhaseFailure(f"step size underflow (h = {h:.3g}) at t = {t:.6g} {self.where}")

    def _result(self, T, X, Z, t_ev, y_ev, z_ev, status, h) -> PhaseResult:
        na = self.fns.na
        return PhaseResult(np.array(T), np.column_stack(X),
                           np.column_stack(Z) if na else np.zeros((0, len(T))),
                           [np.array(v) for v in t_ev],
                           [np.array(v, dtype=float).reshape(len(v), self.fns.nd) for v in y_ev],
                           [np.array(v, dtype=float).reshape(len(v), na) for v in z_ev], status, h,
                           self.n_rhs, self.n_calls)


def _pad_columns(X: np.ndarray, Z: np.ndarray, S: np.ndarray, block: int
                 ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Columns (X, Z, S) padded to a multiple of ``block`` (at least one block) by repeating the
    last column with step size 0, so one mapped CasADi function of that width serves many
    lengths; returns (width, X, Z, S)."""
    n = S.size
    width = max(block, int(math.ceil(n / float(block))) * block)
    pad = width - n
    if pad:
        X = np.hstack([X, np.repeat(X[:, -1:], pad, axis=1)])
        Z = np.hstack([Z, np.repeat(Z[:, -1:], pad, axis=1)]) if Z.shape[0] else np.zeros((0, width))
        S = np.concatenate([S, np.zeros(pad)])
    return width, X, Z, S
