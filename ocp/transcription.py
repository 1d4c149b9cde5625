"""Multi-phase direct multiple-shooting transcription of a periodic SLIP-COP gait.

Each phase has its own free duration and ``N`` shooting intervals; every interval is integrated by
a collocation polynomial (Legendre or Radau, degree ``K``), the COP of ``tan``/``omega2`` stance
legs is an algebraic variable with its residual enforced at every node and collocation point (a
DAE).  Events are equality constraints at phase ends, path constraints hold at interior nodes
only, and periodicity is imposed at the apex with an independent set of conditions (SPEC sec. 3).

Parameters are NLP variables when free and NLP parameters when fixed, so one built
:class:`GaitNLP` is re-solved for new values without rebuilding.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from slipfit.models.dynamics import leg_geometry, phase_model, stance_constants, vbla_angle
from slipfit.models.params import PARAM_NAMES, PARAM_SPECS, ModelConfig

from .collocation import collocation
from .phases import PhasePlan, phase_plan


@dataclass
class _Block:
    name: str
    start: int
    stop: int


class _Builder:
    """Bookkeeping of decision variables, parameters and named constraint groups."""

    def __init__(self) -> None:
        self.x: list[ca.SX] = []
        self.lbx: list[float] = []
        self.ubx: list[float] = []
        self.xblocks: list[_Block] = []
        self.p: list[ca.SX] = []
        self.pnames: list[str] = []
        self.g: list[ca.SX] = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []
        self.groups: list[tuple[str, int, int, str]] = []  # (name, start, stop, "eq"/"ineq")
        self._nx = 0
        self._ng = 0

    def var(self, name: str, n: int = 1, lb: float = -ca.inf, ub: float = ca.inf) -> ca.SX:
        v = ca.SX.sym(name, n)
        self.x.append(v)
        self.lbx += [lb] * n
        self.ubx += [ub] * n
        self.xblocks.append(_Block(name, self._nx, self._nx + n))
        self._nx += n
        return v

    def par(self, name: str, n: int = 1) -> ca.SX:
        v = ca.SX.sym(name, n)
        self.p.append(v)
        self.pnames += [name] if n == 1 else [f"{name}[{i}]" for i in range(n)]
        return v

    def constrain(self, group: str, expr, lb=0.0, ub=0.0) -> None:
        expr = ca.vec(ca.SX(expr) if not isinstance(expr, ca.SX) else expr)
        n = expr.numel()
        if n == 0:
            return
        kind = "eq" if (np.all(np.asarray(lb) == np.asarray(ub))) else "ineq"
        self.g.append(expr)
        self.lbg += list(np.broadcast_to(lb, (n,)).astype(float))
        self.ubg += list(np.broadcast_to(ub, (n,)).astype(float))
        if self.groups and self.groups[-1][0] == group and self.groups[-1][3] == kind \
                and self.groups[-1][2] == self._ng:
            name, s, _, k = self.groups[-1]
            self.groups[-1] = (name, s, self._ng + n, k)
        else:
            self.groups.append((group, self._ng, self._ng + n, kind))
        self._ng += n


@dataclass
class NodeData:
    """Symbolic data of one phase at its mesh nodes and collocation points (time-ordered)."""

    t: list[ca.SX]            # absolute times from the first apex
    xd: list[ca.SX]           # differential states
    za: list[ca.SX]           # algebraic states (may be empty SX)
    cop: list[ca.SX]          # COP of each stance contact
    grf: list[ca.SX]          # [Fx_1, Fy_1, Fx_2, Fy_2, ...] body weights
    is_node: list[bool]       # mesh node (True) or collocation point (False)


@dataclass
class GaitSymbols:
    """Symbolic handles of a built gait NLP, for objectives and outputs (``objective_hook``)."""

    config: ModelConfig
    plan: PhasePlan
    durations: list[ca.SX]
    event_times: list[ca.SX]
    apex0: dict[str, ca.SX]
    params: dict[tuple[str, str], ca.SX]
    p_td: dict[str, ca.SX]
    theta_td: dict[str, ca.SX]
    cop_lo: dict[str, ca.SX]
    nodes: list[NodeData]
    builder: _Builder = field(repr=False)
    hook_params: dict[str, ca.SX] = field(default_factory=dict)

    def parameter(self, name: str, n: int = 1) -> ca.SX:
        """Declare an NLP parameter for the objective (value supplied at solve time by name)."""
        if name in self.hook_params:
            return self.hook_params[name]
        sym = self.builder.par(f"hook:{name}", n)
        self.hook_params[name] = sym
        return sym

    def stance_of(self, leg: str) -> str:
        """The contact of ``leg`` whose touchdown lies inside the horizon."""
        return next(s for s, st in self.plan.stances.items() if st.leg == leg and st.step > 0)

    def spatiotemporal(self) -> dict[str, Any]:
        """Symbolic SPEC section 6 outputs of one stride (two steps; symmetric gaits mirrored)."""
        T = self.durations
        a0 = self.plan.first
        a = self.plan.stances[a0].leg
        b = self.config.other(a)
        b1 = f"{b}1"
        if self.config.symmetric:
            step_t = T[0] + T[1] + T[2]
            ss = T[0] + T[2]
            ds = T[1]
            sl = self.p_td[b1] - self.p_td[a0]
            stance = {a: ss + 2 * ds, b: ss + 2 * ds}
            single = {a: ss, b: ss}
            double = {a: ds, b: ds}
            step_time = {a: step_t, b: step_t}
            step_length = {a: sl, b: sl}
            cop = {a: self.cop_lo[a0] - self.p_td[a0], b: self.cop_lo[a0] - self.p_td[a0]}
            th = {a: self.theta_td[b1], b: self.theta_td[b1]}
        else:
            a2 = f"{a}2"
            stance = {a: T[4] + T[5] + T[0] + T[1], b: T[1] + T[2] + T[3] + T[4]}
            single = {a: T[5] + T[0], b: T[2] + T[3]}
            double = {b: T[1], a: T[4]}
            step_time = {b: T[4] + T[5] + T[0], a: T[1] + T[2] + T[3]}
            step_length = {b: self.p_td[b1] - self.p_td[a0], a: self.p_td[a2] - self.p_td[b1]}
            cop = {a: self.cop_lo[a0] - self.p_td[a0], b: self.cop_lo[b1] - self.p_td[b1]}
            th = {a: self.theta_td[a2], b: self.theta_td[b1]}
        stride_t = step_time[a] + step_time[b]
        stride_l = step_length[a] + step_length[b]
        return {
            "stance_time": stance, "single_support": single, "double_support": double,
            "step_time": step_time, "step_length": step_length,
            "step_frequency": {k: 1 / v for k, v in step_time.items()},
            "single_support_pct": {k: 100 * v / stride_t for k, v in single.items()},
            "double_support_pct": {k: 100 * v / stride_t for k, v in double.items()},
            "cop_displacement": cop, "theta_td": th,
            "stride_time": stride_t, "stride_length": stride_l, "speed": stride_l / stride_t,
            "apex_speed": self.apex0["vx"],
        }


@dataclass
class Layout:
    """Where things live in the NLP's x, p and g vectors (for guesses, results, diagnostics)."""

    x_blocks: list[_Block]
    p_names: list[str]
    groups: list[tuple[str, int, int, str]]


ObjectiveHook = Callable[[GaitSymbols], ca.SX]


class GaitNLP:
    """A built periodic-gait NLP (build once, solve many).

    Parameters
    ----------
    config : ModelConfig
        COP and touchdown laws, legs, symmetry.
    free : list of (name, leg)
        Free model parameters; for symmetric gaits give the first leg only (both legs share).
    gait_quantity : {"apex_speed", "energy"}
        Which gait quantity the case fixes (its value is an NLP parameter).
    gait_free : bool
        Whether that quantity is free (kept close to its given value by the objective).
    n_intervals : int or sequence of int
        Shooting intervals per phase.
    degree, scheme : int, str
        Collocation integrator of each interval.
    objective_hook : callable, optional
        ``hook(symbols) -> SX`` added to the objective (the fitting layer's mismatch terms).
    first_leg : str, optional
        Stance leg at the first apex (default ``config.legs[0]``).
    regularisation : float
        Weight of the closest-to-given term of free parameters.
    """

    def __init__(self, config: ModelConfig, free: list[tuple[str, str]] = (), *,
                 gait_quantity: str = "apex_speed", gait_free: bool = False,
                 n_intervals: int | list[int] = 12, degree: int = 3, scheme: str = "legendre",
                 objective_hook: ObjectiveHook | None = None, first_leg: str | None = None,
                 regularisation: float = 1.0) -> None:
        self.config = config
        self.free = list(free)
        self.gait_quantity = gait_quantity
        self.gait_free = gait_free
        self.plan = phase_plan(config.legs, config.symmetric, first_leg)
        nph = len(self.plan.phases)
        self.n_intervals = [n_intervals] * nph if isinstance(n_intervals, int) else list(n_intervals)
        if len(self.n_intervals) != nph:
            raise ValueError(f"n_intervals needs {nph} entries, got {self.n_intervals}")
        self.colloc = collocation(degree, scheme)
        self.regularisation = regularisation
        self._solvers: dict[str, ca.Function] = {}
        self._build(objective_hook)

    # ------------------------------------------------------------------ build
    def _build(self, hook: ObjectiveHook | None) -> None:
        cfg, plan, B = self.config, self.plan, _Builder()
        legs = cfg.legs
        # parameters: symmetric gaits share one symbol per name
        params: dict[tuple[str, str], ca.SX] = {}
        self.param_given: dict[tuple[str, str], ca.SX] = {}
        free_set = set(self.free)
        for name in PARAM_NAMES:
            for i, leg in enumerate(legs):
                if cfg.symmetric and i == 1:
                    params[(name, leg)] = params[(name, legs[0])]
                    continue
                key = (name, leg)
                if key in free_set:
                    lo, hi = PARAM_SPECS[name].fit_bounds
                    params[key] = B.var(f"param:{name}.{leg}", 1, lo, hi)
                    self.param_given[key] = B.par(f"given:{name}.{leg}")
                else:
                    params[key] = B.par(f"param:{name}.{leg}")
        gq = B.par(f"gait:{self.gait_quantity}")
        leg_par = {leg: {n: params[(n, leg)] for n in PARAM_NAMES} for leg in legs}

        # phase durations
        T = [B.var(f"T{ph.index}", 1, 1e-3, 20.0) for ph in plan.phases]
        # first apex: x = 0, vy = 0
        a0 = plan.first
        leg_a = plan.stances[a0].leg
        y0 = B.var("apex:y", 1, 0.05, 1.5)
        vx0 = B.var("apex:vx", 1, 1e-3, 10.0)
        omega1 = cfg.cop == "omega1"
        algebraic = cfg.cop in ("tan", "omega2")
        law0 = B.var("apex:law", 2) if omega1 else ca.SX(0, 1)
        p_td: dict[str, ca.SX] = {a0: B.var(f"p_td:{a0}")}
        theta_td: dict[str, ca.SX] = {}
        vbla = cfg.touchdown == "vbla"
        for s, st in plan.stances.items():
            if vbla:
                theta_td[s] = B.var(f"theta_td:{s}", 1, 1e-3, math.pi / 2 - 1e-3)
            else:
                theta_td[s] = leg_par[st.leg]["td_angle"]

        def consts(s: str) -> list:
            return stance_constants(p_td[s], theta_td[s], leg_par[plan.stances[s].leg])

        C, D, tau, K = self.colloc.C, self.colloc.D, self.colloc.tau, self.colloc.degree
        nodes: list[NodeData] = []
        xd_prev = ca.vertcat(0, y0, vx0, 0, law0)
        za_prev: dict[str, ca.SX] = {}
        cop_lo: dict[str, ca.SX] = {}
        t0 = ca.SX(0)
        event_times: list[ca.SX] = []
        self.phase_sizes: list[dict[str, int]] = []  # per phase: N, nd, na
        for ph, N in zip(plan.phases, self.n_intervals):
            pm = phase_model(cfg.cop, len(ph.stances))
            label = ph.label(plan.stances)
            c = ca.vertcat(*[ca.vertcat(*consts(s)) for s in ph.stances])
            h = T[ph.index] / N
            # start node: continuity by substitution; new contacts start at their touchdown
            if ph.index == 0:
                xd_start = xd_prev
                if algebraic:
                    za_start = B.var(f"ph0:z0", 1)
                    B.constrain(f"COP law at first apex ({leg_a})", pm.alg(xd_start, za_start, c))
                else:
                    za_start = ca.SX(0, 1)
            else:
                com = xd_prev[:4]
                law = []
                for j, s in enumerate(ph.stances):
                    if omega1:
                        if s in prev_stances:
                            jj = prev_stances.index(s)
                            law.append(xd_prev[4 + 2 * jj: 6 + 2 * jj])
                        else:
                            law.append(ca.vertcat(0, leg_par[plan.stances[s].leg]["u_td"]))
                xd_start = ca.vertcat(com, *law)
                if algebraic:
                    za_start = ca.vertcat(*[za_prev[s] if s in za_prev else p_td[s] for s in ph.stances])
                else:
                    za_start = ca.SX(0, 1)
            Xn = [xd_start]
            Zn = [za_start]
            Xv = B.var(f"ph{ph.index}:X", pm.nd * N)
            Xcv = B.var(f"ph{ph.index}:Xc", pm.nd * N * K)
            Zv = B.var(f"ph{ph.index}:Z", pm.na * N) if pm.na else ca.SX(0, 1)
            Zcv = B.var(f"ph{ph.index}:Zc", pm.na * N * K) if pm.na else ca.SX(0, 1)
            self.phase_sizes.append({"N": N, "nd": pm.nd, "na": pm.na})
            nd_t, nd_x, nd_z, nd_node = [t0], [xd_start], [za_start], [True]
            dyn, alg_res = [], []
            for k in range(N):
                xk = Xn[-1]
                xc = [Xcv[(k * K + j) * pm.nd:(k * K + j + 1) * pm.nd] for j in range(K)]
                zc = [Zcv[(k * K + j) * pm.na:(k * K + j + 1) * pm.na] for j in range(K)] if pm.na else [ca.SX(0, 1)] * K
                pts = [xk] + xc
                for j in range(1, K + 1):
                    xp = sum(C[r, j] * pts[r] for r in range(K + 1))
                    dyn.append(xp - h * pm.ode(xc[j - 1], zc[j - 1], c))
                    if pm.na:
                        alg_res.append(pm.alg(xc[j - 1], zc[j - 1], c))
                    nd_t.append(t0 + h * (k + tau[j]))
                    nd_x.append(xc[j - 1])
                    nd_z.append(zc[j - 1])
                    nd_node.append(False)
                xend = sum(D[r] * pts[r] for r in range(K + 1))
                xnext = Xv[k * pm.nd:(k + 1) * pm.nd]
                dyn.append(xnext - xend)
                znext = Zv[k * pm.na:(k + 1) * pm.na] if pm.na else ca.SX(0, 1)
                if pm.na:
                    alg_res.append(pm.alg(xnext, znext, c))
                Xn.append(xnext)
                Zn.append(znext)
                nd_t.append(t0 + h * (k + 1))
                nd_x.append(xnext)
                nd_z.append(znext)
                nd_node.append(True)
            B.constrain(f"dynamics, {label}", ca.vertcat(*dyn))
            if alg_res:
                B.constrain(f"COP law, {label}", ca.vertcat(*alg_res))
            # path constraints at interior mesh nodes only
            path_l, path_y, path_sing = [], [], []
            # (interior mesh nodes and collocation points; never the TD/LO nodes, where l = 1 is
            # an equality and a duplicate inequality breaks constraint qualification)
            for k in range(1, len(nd_x) - 1):
                ls = pm.length(nd_x[k], nd_z[k], c)
                path_l.append(ls)
                path_y.append(nd_x[k][1])
                if cfg.cop == "omega2":
                    for j, s in enumerate(ph.stances):
                        path_sing.append(1 + leg_par[plan.stances[s].leg]["mu"] * nd_x[k][1] / ls[j]**2)
            if path_l:
                B.constrain(f"springs never pull (l <= 1), {label}", ca.vertcat(*path_l), -ca.inf, 1.0)
                B.constrain(f"COM above ground, {label}", ca.vertcat(*path_y), 0.05, ca.inf)
            if cfg.cop == "tan":
                # the COP stays on the main branch of the tan law, between its poles at
                # s - d/2 = +-n_gamma d/4 (other branches solve the residual too)
                br = []
                for k in range(len(nd_x)):
                    for j, s in enumerate(ph.stances):
                        lp = leg_par[plan.stances[s].leg]
                        half = lp["n_gamma"] * lp["d"] / 4
                        br.append((pm.cop(nd_x[k], nd_z[k], c)[j] - p_td[s] - lp["d"] / 2) / half)
                B.constrain(f"tan COP on its main branch, {label}", ca.vertcat(*br), -0.999, 0.999)
            if ph.kind == "SS":
                # the apex is the HIGHEST point of single support (SPEC sec. 3: stiff legs bounce)
                y_ref = xd_start[1] if ph.end_event == "TD" else Xn[-1][1]
                B.constrain(f"apex is the highest point, {label}",
                            ca.vertcat(*[y_ref - nd_x[k][1] for k in range(1, len(nd_x) - 1)]), 0.0, ca.inf)
            if path_sing:
                B.constrain(f"omega2 DAE regular (1 + mu y/l^2 > 0), {label}", ca.vertcat(*path_sing), 0.05, ca.inf)
            nd_cop = [pm.cop(x, z, c) for x, z in zip(nd_x, nd_z)]
            nd_grf = [pm.grf(x, z, c) for x, z in zip(nd_x, nd_z)]
            nodes.append(NodeData(nd_t, nd_x, nd_z, nd_cop, nd_grf, nd_node))
            # end event
            xe, ze = Xn[-1], Zn[-1]
            t_end = t0 + T[ph.index]
            event_times.append(t_end)
            ev = plan.stances[ph.event_stance]
            ev_label = f"{ {'TD': 'touchdown', 'LO': 'lift-off', 'APEX': 'apex'}[ph.end_event]} of {ev.leg}, step {ph.step}"
            x_e, y_e, vx_e, vy_e = xe[0], xe[1], xe[2], xe[3]
            if ph.end_event == "TD":
                s = ph.event_stance
                if vbla:
                    th = vbla_angle(vx_e, vy_e, leg_par[ev.leg]["rho"], cfg.vbla_normalised)
                    B.constrain(ev_label + " (VBLA angle)", theta_td[s] - th)
                B.constrain(ev_label + " (height y = cos theta_td)", y_e - ca.cos(theta_td[s]))
                B.constrain(ev_label + " (descending, vy <= 0)", vy_e, -ca.inf, 0.0)
                if s not in p_td:
                    p_td[s] = B.var(f"p_td:{s}")
                B.constrain(ev_label + " (heel position)", p_td[s] - (x_e + ca.sin(theta_td[s])))
                # the new leg must compress from touchdown on (else its spring would pull at once)
                pm_ds = phase_model(cfg.cop, 2)
                xd_ds = xe[:4]
                if omega1:
                    xd_ds = ca.vertcat(xd_ds, xe[4:6], 0, leg_par[ev.leg]["u_td"])
                za_ds = ca.vertcat(ze, p_td[s]) if pm.na else ca.SX(0, 1)
                c_ds = ca.vertcat(c, ca.vertcat(*consts(s)))
                sp_new = pm_ds.cop_speed(xd_ds, za_ds, c_ds)[1]
                dx_new = x_e - p_td[s]
                B.constrain(ev_label + " (new leg compressing)", dx_new * (vx_e - sp_new) + y_e * vy_e,
                            -ca.inf, 0.0)
            elif ph.end_event == "LO":
                j = ph.stances.index(ph.event_stance)
                cop_e = pm.cop(xe, ze, c)[j]
                sp_e = pm.cop_speed(xe, ze, c)[j]
                dx, l, _ = leg_geometry(x_e, y_e, cop_e)
                B.constrain(ev_label + " (l = 1)", l - 1)
                B.constrain(ev_label + " (leg lengthening)", (dx * (vx_e - sp_e) + y_e * vy_e) / l, 0.0, ca.inf)
                cop_lo[ph.event_stance] = cop_e
            else:  # apex
                B.constrain(ev_label + " (vy = 0)", vy_e)
                ay = pm.ode(xe, ze, c)[3]
                B.constrain(ev_label + " (a maximum, ay <= 0)", ay, -ca.inf, 0.0)
            prev_stances = ph.stances
            xd_prev = xe
            za_prev = {s: ze[j] for j, s in enumerate(ph.stances)} if pm.na else {}
            t0 = t_end

        # periodicity (SPEC section 3: an independent set)
        last = plan.last
        pm1 = phase_model(cfg.cop, 1)
        c_last = ca.vertcat(*consts(last))
        cop_end = pm1.cop(xd_prev, ca.vertcat(*[za_prev[last]]) if algebraic else ca.SX(0, 1), c_last)[0]
        c0 = ca.vertcat(*consts(a0))
        z0 = nodes[0].za[0]
        cop0 = pm1.cop(nodes[0].xd[0], z0, c0)[0]
        dx0 = 0 - cop0
        dx_end = xd_prev[0] - cop_end
        per = [dx_end - dx0, xd_prev[1] - y0]
        moving = cfg.cop != "fixed"
        if moving and not cfg.symmetric:
            per.append(xd_prev[2] - vx0)
        if omega1:
            per.append(xd_prev[4:6] - law0)
        if vbla:
            per.append(theta_td[last] - theta_td[a0])
        B.constrain("periodicity at apex", ca.vertcat(*per))

        # gait quantity
        energy0 = pm1.energy(nodes[0].xd[0], z0, c0)
        gait_val = vx0 if self.gait_quantity == "apex_speed" else energy0
        obj = ca.SX(0)
        if self.gait_free:
            obj += self.regularisation * ((gait_val - gq) / gq) ** 2
        else:
            B.constrain(f"gait quantity ({self.gait_quantity})", gait_val - gq)
        for key, given in self.param_given.items():
            scale = max(abs(PARAM_SPECS[key[0]].default), 0.1)
            obj += self.regularisation * ((params[key] - given) / ca.fmax(ca.fabs(given), scale)) ** 2

        self.symbols = GaitSymbols(cfg, plan, T, event_times, {"y": y0, "vx": vx0, "dx": dx0,
                                   "energy": energy0, "law": law0}, params, p_td, theta_td,
                                   cop_lo, nodes, B)
        if hook is not None:
            obj += hook(self.symbols)
        self.builder = B
        self.x = ca.vertcat(*B.x)
        self.p = ca.vertcat(*B.p)
        self.g = ca.vertcat(*B.g)
        self.f = obj
        self.lbx, self.ubx = np.array(B.lbx), np.array(B.ubx)
        self.lbg, self.ubg = np.array(B.lbg), np.array(B.ubg)
        self.layout = Layout(B.xblocks, B.pnames, B.groups)
        # numeric evaluators of everything a result needs, from x and p
        sym = self.symbols
        outs = sym.spatiotemporal()
        flat_out, self._out_keys = [], []
        for name, val in outs.items():
            if isinstance(val, dict):
                for leg, e in val.items():
                    flat_out.append(e)
                    self._out_keys.append((name, leg))
            else:
                flat_out.append(val)
                self._out_keys.append((name, None))
        self._eval_outputs = ca.Function("outputs", [self.x, self.p], [ca.vertcat(*flat_out)])
        events = []
        self._event_keys = []
        for ph, t in zip(plan.phases, event_times):
            st = plan.stances[ph.event_stance]
            if ph.end_event == "TD":
                pval = p_td[ph.event_stance]
            elif ph.end_event == "LO":
                pval = cop_lo[ph.event_stance]
            else:
                j = ph.stances.index(ph.event_stance)
                pval = nodes[ph.index].cop[-1][j]
            events += [t, pval]
            self._event_keys.append((st.leg, ph.end_event, ph.event_stance))
        self._eval_events = ca.Function("events", [self.x, self.p], [ca.vertcat(*events)])
        apex_state = [dx0, y0, vx0, nodes[0].cop[0][0] - p_td[a0], theta_td[a0]]
        sp0 = pm1.cop_speed(nodes[0].xd[0], z0, c0)[0]
        apex_state.append(sp0)
        self._eval_apex = ca.Function("apex", [self.x, self.p], [ca.vertcat(*apex_state)])
        self._eval_params = ca.Function("params", [self.x, self.p],
                                        [ca.vertcat(*[params[(n, l)] for n in PARAM_NAMES for l in legs])])

    # ------------------------------------------------------------------ solving
    def solver(self, warm: bool = False, ipopt: dict | None = None) -> ca.Function:
        """The IPOPT solver (built once per option set, cached)."""
        key = ("warm" if warm else "cold") + repr(sorted((ipopt or {}).items()))
        if key not in self._solvers:
            opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                    "ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 300,
                    "ipopt.linear_solver": "mumps", "ipopt.mu_strategy": "adaptive"}
            if warm:
                opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-9,
                             "ipopt.warm_start_bound_push": 1e-12, "ipopt.warm_start_slack_bound_push": 1e-12,
                             "ipopt.warm_start_mult_bound_push": 1e-12, "ipopt.mu_strategy": "monotone"})
            for k, v in (ipopt or {}).items():
                opts[k if "." in k or k in ("print_time",) else f"ipopt.{k}"] = v
            nlp = {"x": self.x, "p": self.p, "f": self.f, "g": self.g}
            self._solvers[key] = ca.nlpsol("gait", "ipopt", nlp, opts)
        return self._solvers[key]

    def parameter_vector(self, params, gait_value: float, hook_values: dict[str, Any] | None = None) -> np.ndarray:
        """NLP parameter vector from a :class:`~slipfit.models.params.Params` and hook values."""
        vals = []
        hook_values = hook_values or {}
        for name in self.layout.p_names:
            kind, _, rest = name.partition(":")
            if kind in ("param", "given"):
                pname, _, leg = rest.partition(".")
                vals.append(params.get(pname, leg))
            elif kind == "gait":
                vals.append(gait_value)
            elif kind == "hook":
                base, _, idx = rest.partition("[")
                if base not in hook_values:
                    raise ValueError(f"objective parameter {base!r} has no value")
                v = np.atleast_1d(np.asarray(hook_values[base], dtype=float)).ravel()
                vals.append(v[int(idx[:-1])] if idx else float(v[0]))
            else:  # pragma: no cover - layout names are generated above
                raise RuntimeError(name)
        return np.array(vals, dtype=float)

    def block(self, name: str) -> slice:
        for b in self.layout.x_blocks:
            if b.name == name:
                return slice(b.start, b.stop)
        raise KeyError(name)

    def has_block(self, name: str) -> bool:
        return any(b.name == name for b in self.layout.x_blocks)

    def evaluate(self, x: np.ndarray, p: np.ndarray) -> dict[str, Any]:
        """Outputs, events, apex and parameters of an NLP point (numeric)."""
        outs = np.array(self._eval_outputs(x, p)).ravel()
        outputs: dict[str, Any] = {}
        for (name, leg), v in zip(self._out_keys, outs):
            if leg is None:
                outputs[name] = float(v)
            else:
                outputs.setdefault(name, {})[leg] = float(v)
        ev = np.array(self._eval_events(x, p)).ravel()
        events = [{"leg": leg, "kind": kind, "t": float(ev[2 * i]), "p": float(ev[2 * i + 1]), "stance": s}
                  for i, (leg, kind, s) in enumerate(self._event_keys)]
        ap = np.array(self._eval_apex(x, p)).ravel()
        apex = {"leg": self.plan.stances[self.plan.first].leg, "dx": ap[0], "y": ap[1], "vx": ap[2],
                "cop_progress": ap[3], "theta_td": ap[4], "cop_speed": ap[5]}
        pv = np.array(self._eval_params(x, p)).ravel()
        legs = self.config.legs
        params = {n: {l: float(pv[i * 2 + j]) for j, l in enumerate(legs)} for i, n in enumerate(PARAM_NAMES)}
        return {"outputs": outputs, "events": events, "apex": {k: float(v) if k != "leg" else v for k, v in apex.items()},
                "params": params}

    def violations(self, g: np.ndarray, tol: float = 1e-6) -> list[tuple[str, float]]:
        """Constraint groups violated by more than ``tol`` at constraint values ``g``."""
        out = []
        for name, s, e, _ in self.layout.groups:
            gi = g[s:e]
            viol = np.maximum(self.lbg[s:e] - gi, 0) + np.maximum(gi - self.ubg[s:e], 0)
            m = float(np.max(viol)) if viol.size else 0.0
            if m > tol:
                out.append((name, m))
        out.sort(key=lambda t: -t[1])
        return out
