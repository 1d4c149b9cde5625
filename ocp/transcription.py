"""Multi-phase direct multiple-shooting transcription of a periodic SLIP-COP gait.

Each phase has its own free duration and ``N`` shooting intervals; every interval is integrated by
a collocation polynomial (Legendre or Radau, degree ``K``), the COP of a stance leg under an
algebraic COP law is an algebraic variable with its residual enforced at every node and
collocation point (a DAE).  Events are equality constraints at phase ends, path constraints hold
at interior nodes only, and periodicity is imposed at the apex with an independent set of
conditions (SPEC sec. 3).  Everything law-specific comes from the laws' records
(:mod:`slipfit.models.laws`).

Parameters are NLP variables when free and NLP parameters when fixed, so one built
:class:`GaitNLP` is re-solved for new values without rebuilding.  The build is a sequence of
named steps (:meth:`GaitNLP._build`): parameters, horizon unknowns, phases (dynamics, COP law,
path constraints, end events), periodicity, objective, evaluators; its result's layout is the
typed :class:`~slipfit.ocp.layout.VariableLayout`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable

import casadi as ca
import numpy as np

from slipfit.models.dynamics import phase_model
from slipfit.models.laws import Stance, leg_geometry, stance_constants
from slipfit.models.outputs import StrideEvents, nlp_outputs
from slipfit.models.params import PARAM_NAMES, PARAM_SPECS, ModelConfig

from .collocation import collocation
from .layout import Block, Group, NLPBuilder, ParamKey, PhaseBlocks, VariableLayout
from .phases import PhasePlan, phase_plan

__all__ = ["NodeData", "GaitSymbols", "GaitNLP", "ObjectiveHook", "Block", "Group", "ParamKey",
           "VariableLayout"]

EVENT_NAMES = {"TD": "touchdown", "LO": "lift-off", "APEX": "apex"}


@dataclass
class NodeData:
    """Symbolic data of one phase at its mesh nodes and collocation points (time-ordered)."""

    t: list[ca.SX]            # absolute times from the first apex
    xd: list[ca.SX]           # differential states
    za: list[ca.SX]           # algebraic states (may be empty SX)
    cop: list[ca.SX]          # COP of each stance contact
    grf: list[ca.SX]          # [Fx_1, Fy_1, Fx_2, Fy_2, ...] body weights
    is_node: list[bool]       # mesh node (True) or collocation point (False)
    stances: tuple[str, ...] = ()   # the phase's contacts (trailing first)
    cop_speed: list[ca.SX] = field(default_factory=list)  # dp/dt of each stance contact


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
    builder: NLPBuilder = field(repr=False)
    hook_params: dict[Hashable, ca.SX] = field(default_factory=dict)
    theta_lo: dict[str, ca.SX] = field(default_factory=dict)
    stance_consts: dict[str, dict[str, ca.SX]] = field(default_factory=dict)

    def parameter(self, key: Hashable, n: int = 1) -> ca.SX:
        """Declare an NLP parameter for the objective under ``key`` (any hashable; its value is
        supplied at solve time in ``hook_values[key]``)."""
        if key in self.hook_params:
            return self.hook_params[key]
        sym = self.builder.par(ParamKey.hook(key), n)
        self.hook_params[key] = sym
        return sym

    def stance_of(self, leg: str) -> str:
        """The contact of ``leg`` whose touchdown lies inside the horizon."""
        return next(s for s, st in self.plan.stances.items() if st.leg == leg and st.step > 0)

    def stride_events(self) -> StrideEvents:
        """The stride's events as symbols (two steps; a symmetric gait's second step mirrors the
        first: same durations, the second step's COPs shifted by one step length)."""
        E, pl = self.event_times, self.plan
        a0 = pl.first
        a = pl.stances[a0].leg
        b = self.config.other(a)
        b1 = f"{b}1"
        if self.config.symmetric:
            Ts = E[2]
            sl = self.p_td[b1] - self.p_td[a0]
            return StrideEvents(
                a, b, 2 * Ts, E[0], E[1], Ts + E[0], Ts + E[1],
                self.p_td[a0], self.p_td[b1], self.cop_lo[a0], self.p_td[b1] + sl, self.cop_lo[a0] + sl,
                self.theta_td[b1], self.theta_td[b1], self.theta_lo[a0], self.theta_lo[a0],
                self.apex0["vx"], self.apex0["energy"])
        a2 = f"{a}2"
        return StrideEvents(
            a, b, E[5], E[0], E[1], E[3], E[4],
            self.p_td[a0], self.p_td[b1], self.cop_lo[a0], self.p_td[a2], self.cop_lo[b1],
            self.theta_td[b1], self.theta_td[a2], self.theta_lo[a0], self.theta_lo[b1],
            self.apex0["vx"], self.apex0["energy"])

    def stance_fy(self, leg: str) -> list:
        """Vertical GRF of ``leg`` at every node of its stance over the stride (a symmetric gait:
        of either leg, whose contacts in the horizon together make one whole stance)."""
        out = []
        for nd in self.nodes:
            for j, s in enumerate(nd.stances):
                if self.config.symmetric or self.plan.stances[s].leg == leg:
                    out += [g[2 * j + 1] for g in nd.grf]
        return out

    def com_heights(self) -> list:
        """COM height at every node of the horizon."""
        return [x[1] for nd in self.nodes for x in nd.xd]

    def spatiotemporal(self) -> dict[str, Any]:
        """Symbolic SPEC section 6 outputs of one stride that the NLP expresses (their records in
        :data:`slipfit.models.outputs.OUTPUTS`: the same formulas as the re-simulated values)."""
        ev = self.stride_events()
        return {spec.name: spec.symbolic(self, ev) for spec in nlp_outputs()}


ObjectiveHook = Callable[[GaitSymbols], ca.SX]


@dataclass
class _Horizon:
    """Unknowns and symbols shared by the build steps."""

    params: dict[tuple[str, str], ca.SX]
    leg_par: dict[str, dict[str, ca.SX]]
    leg_data: dict[str, list]
    gait: ca.SX
    T: list[ca.SX]
    y0: ca.SX
    vx0: ca.SX
    law0: ca.SX
    p_td: dict[str, ca.SX]
    theta_td: dict[str, ca.SX]
    nodes: list[NodeData] = field(default_factory=list)
    cop_lo: dict[str, ca.SX] = field(default_factory=dict)
    theta_lo: dict[str, ca.SX] = field(default_factory=dict)
    event_times: list[ca.SX] = field(default_factory=list)
    xd_end: ca.SX | None = None
    za_end: dict[str, ca.SX] = field(default_factory=dict)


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
    touchdown_guard : bool
        Hold the swing foot above the ground (y >= cos theta_td) at every interior node from the
        apex to its touchdown (see :class:`slipfit.ocp.solve.SolveOptions`).
    regularisation : float
        Weight of the closest-to-given term of free parameters.
    """

    def __init__(self, config: ModelConfig, free: list[tuple[str, str]] = (), *,
                 gait_quantity: str = "apex_speed", gait_free: bool = False,
                 n_intervals: int | list[int] = 12, degree: int = 3, scheme: str = "legendre",
                 objective_hook: ObjectiveHook | None = None, first_leg: str | None = None,
                 regularisation: float = 1.0, touchdown_guard: bool = False) -> None:
        self.config = config
        self.touchdown_guard = bool(touchdown_guard)
        self.law = config.cop_law
        self.td_law = config.touchdown_law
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
        self.param_names: tuple[str, ...] = tuple(PARAM_NAMES)
        self._solvers: dict[str, ca.Function] = {}
        self._build(objective_hook)

    # ------------------------------------------------------------------ build
    def _build(self, hook: ObjectiveHook | None) -> None:
        B = NLPBuilder()
        hz = self._declare_unknowns(B)
        for ph, N in zip(self.plan.phases, self.n_intervals):
            self._transcribe_phase(B, hz, ph, N)
        self._impose_periodicity(B, hz)
        obj = self._objective(B, hz)
        self.symbols = GaitSymbols(self.config, self.plan, hz.T, hz.event_times, self._apex0, hz.params,
                                   hz.p_td, hz.theta_td, hz.cop_lo, hz.nodes, B,
                                   theta_lo=hz.theta_lo,
                                   stance_consts={s: self._const_dict(hz, s) for s in self.plan.stances})
        if hook is not None:
            obj += hook(self.symbols)
        self.builder = B
        self.x = ca.vertcat(*B.x)
        self.p = ca.vertcat(*B.p)
        self.g = ca.vertcat(*B.g)
        self.f = obj
        self.lbx, self.ubx = np.array(B.lbx), np.array(B.ubx)
        self.lbg, self.ubg = np.array(B.lbg), np.array(B.ubg)
        self.layout: VariableLayout = B.layout()
        self.phase_sizes = [{"N": pb.N, "nd": pb.nd, "na": pb.na} for pb in self.layout.phases]
        self._build_evaluators(hz)

    def _declare_unknowns(self, B: NLPBuilder) -> _Horizon:
        """Model parameters (variables when free, parameters when fixed; symmetric gaits share
        one symbol per name), law data, gait quantity, phase durations, the first apex and the
        touchdown unknowns."""
        cfg, plan = self.config, self.plan
        legs = cfg.legs
        params: dict[tuple[str, str], ca.SX] = {}
        self.param_given: dict[tuple[str, str], ca.SX] = {}
        free_set = set(self.free)
        for name in self.param_names:
            for i, leg in enumerate(legs):
                if cfg.symmetric and i == 1:
                    params[(name, leg)] = params[(name, legs[0])]
                    continue
                key = (name, leg)
                if key in free_set:
                    lo, hi = PARAM_SPECS[name].fit_bounds
                    params[key] = B.var(f"param:{name}.{leg}", 1, lo, hi)
                    self.param_given[key] = B.par(ParamKey("given", name, leg))
                else:
                    params[key] = B.par(ParamKey("param", name, leg))
        leg_data: dict[str, list] = {leg: [] for leg in legs}
        data = self.law.data
        if data is not None:
            for i, leg in enumerate(legs):
                if cfg.symmetric and i == 1:
                    leg_data[leg] = leg_data[legs[0]]
                    continue
                leg_data[leg] = ca.vertsplit(B.par(ParamKey("data", data.name, leg), data.size))
        gq = B.par(ParamKey("gait", self.gait_quantity))
        leg_par = {leg: {n: params[(n, leg)] for n in self.param_names} for leg in legs}

        T = [B.var(f"T{ph.index}", 1, 1e-3, 20.0) for ph in plan.phases]
        y0 = B.var("apex:y", 1, 0.05, 1.5)
        vx0 = B.var("apex:vx", 1, 1e-3, 10.0)
        law0 = B.var("apex:law", self.law.n_states) if self.law.is_differential else ca.SX(0, 1)
        a0 = plan.first
        p_td: dict[str, ca.SX] = {a0: B.var(f"p_td:{a0}")}
        theta_td: dict[str, ca.SX] = {}
        for s, st in plan.stances.items():
            if self.td_law.state_dependent:
                theta_td[s] = B.var(f"theta_td:{s}", 1, 1e-3, math.pi / 2 - 1e-3)
            else:
                theta_td[s] = self.td_law.angle(None, None, leg_par[st.leg], cfg.vbla_normalised)
        return _Horizon(params, leg_par, leg_data, gq, T, y0, vx0, law0, p_td, theta_td)

    def _consts(self, hz: _Horizon, s: str) -> list:
        leg = self.plan.stances[s].leg
        return stance_constants(self.law, hz.p_td[s], hz.theta_td[s], hz.leg_par[leg], hz.leg_data[leg])

    def _const_dict(self, hz: _Horizon, s: str) -> dict[str, ca.SX]:
        return dict(zip(self.law.stance_constant_names(), self._consts(hz, s)))

    def _phase_start(self, B: NLPBuilder, hz: _Horizon, ph, pm, c) -> tuple[ca.SX, ca.SX]:
        """Start node of a phase: continuity by substitution; new contacts start at touchdown."""
        law, plan = self.law, self.plan
        if ph.index == 0:
            xd_start = ca.vertcat(0, hz.y0, hz.vx0, 0, hz.law0)
            if law.is_algebraic:
                za_start = B.var("ph0:z0", 1)
                leg_a = plan.stances[plan.first].leg
                B.constrain(f"COP law at first apex ({leg_a})", pm.alg(xd_start, za_start, c))
            else:
                za_start = ca.SX(0, 1)
            return xd_start, za_start
        prev = plan.phases[ph.index - 1].stances
        n = law.n_states
        states = []
        if law.is_differential:
            for s in ph.stances:
                if s in prev:
                    jj = prev.index(s)
                    states.append(hz.xd_end[4 + n * jj: 4 + n * (jj + 1)])
                else:
                    states.append(ca.vertcat(*law.touchdown_states(hz.leg_par[plan.stances[s].leg])))
        xd_start = ca.vertcat(hz.xd_end[:4], *states)
        if law.is_algebraic:
            za_start = ca.vertcat(*[hz.za_end[s] if s in hz.za_end else hz.p_td[s] for s in ph.stances])
        else:
            za_start = ca.SX(0, 1)
        return xd_start, za_start

    def _transcribe_phase(self, B: NLPBuilder, hz: _Horizon, ph, N: int) -> None:
        """Collocation of one phase: dynamics, COP law, path constraints and its end event."""
        cfg, plan, law = self.config, self.plan, self.law
        pm = phase_model(cfg.cop, len(ph.stances))
        label = ph.label(plan.stances)
        c = ca.vertcat(*[ca.vertcat(*self._consts(hz, s)) for s in ph.stances])
        h = hz.T[ph.index] / N
        C, D, tau, K = self.colloc.C, self.colloc.D, self.colloc.tau, self.colloc.degree
        t0 = hz.event_times[-1] if hz.event_times else ca.SX(0)
        xd_start, za_start = self._phase_start(B, hz, ph, pm, c)
        Xn, Zn = [xd_start], [za_start]
        Xv = B.var(f"ph{ph.index}:X", pm.nd * N)
        Xcv = B.var(f"ph{ph.index}:Xc", pm.nd * N * K)
        Zv = B.var(f"ph{ph.index}:Z", pm.na * N) if pm.na else ca.SX(0, 1)
        Zcv = B.var(f"ph{ph.index}:Zc", pm.na * N * K) if pm.na else ca.SX(0, 1)
        blocks = [B.slice(f"ph{ph.index}:{n}") for n in ("X", "Xc", "Z", "Zc")]
        B.phases.append(PhaseBlocks(ph.index, N, pm.nd, pm.na, *blocks))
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
        nd_cop = [pm.cop(x, z, c) for x, z in zip(nd_x, nd_z)]
        self._path_constraints(B, hz, ph, pm, c, label, nd_x, nd_z, nd_cop, xd_start, Xn)
        nd_grf = [pm.grf(x, z, c) for x, z in zip(nd_x, nd_z)]
        nd_sp = [pm.cop_speed(x, z, c) for x, z in zip(nd_x, nd_z)]
        hz.nodes.append(NodeData(nd_t, nd_x, nd_z, nd_cop, nd_grf, nd_node, tuple(ph.stances), nd_sp))
        t_end = t0 + hz.T[ph.index]
        hz.event_times.append(t_end)
        self._end_event(B, hz, ph, pm, c, Xn[-1], Zn[-1])
        hz.xd_end = Xn[-1]
        hz.za_end = {s: Zn[-1][j] for j, s in enumerate(ph.stances)} if pm.na else {}

    def _path_constraints(self, B, hz, ph, pm, c, label, nd_x, nd_z, nd_cop, xd_start, Xn) -> None:
        """Springs never pull, COM above ground, the law's own constraints, apex highest."""
        law, plan = self.law, self.plan
        consts = {s: self._const_dict(hz, s) for s in ph.stances}
        path_l, path_y = [], []
        lengths = {}  # leg lengths at the interior nodes, shared by the law's constraints
        # (interior mesh nodes and collocation points; never the TD/LO nodes, where l = 1 is
        # an equality and a duplicate inequality breaks constraint qualification)
        for k in range(1, len(nd_x) - 1):
            lengths[k] = pm.length(nd_x[k], nd_z[k], c)
            path_l.append(lengths[k])
            path_y.append(nd_x[k][1])
        if path_l:
            B.constrain(f"springs never pull (l <= 1), {label}", ca.vertcat(*path_l), -ca.inf, 1.0)
            B.constrain(f"COM above ground, {label}", ca.vertcat(*path_y), 0.05, ca.inf)

        def law_path(pc) -> None:
            ks = range(1, len(nd_x) - 1) if pc.interior else range(len(nd_x))
            expr = []
            for k in ks:
                x = nd_x[k]
                for j, s in enumerate(ph.stances):
                    l = lengths[k][j] if k in lengths else None
                    expr.append(pc.expr(Stance(x[0], x[1], x[2], x[3], nd_cop[k][j], consts[s], l=l)))
            if expr:
                B.constrain(f"{pc.label}, {label}", ca.vertcat(*expr), pc.lower, pc.upper)

        # constraints of the law at every node, then the apex, then those at interior nodes
        for pc in law.path_constraints:
            if not pc.interior:
                law_path(pc)
        if ph.kind == "SS":
            # the apex is the HIGHEST point of single support (SPEC sec. 3: stiff legs bounce)
            y_ref = xd_start[1] if ph.end_event == "TD" else Xn[-1][1]
            B.constrain(f"apex is the highest point, {label}",
                        ca.vertcat(*[y_ref - nd_x[k][1] for k in range(1, len(nd_x) - 1)]), 0.0, ca.inf)
        if self.touchdown_guard and ph.kind == "SS" and ph.end_event == "TD" and len(nd_x) > 2:
            # touchdown is the FIRST descent of y to cos(theta_td) (SPEC sec. 3; the simulator's
            # event): the swing foot stays above the ground from the apex to its touchdown, the
            # twin of "springs never pull" for lift-off.  Without it a bouncing single support
            # can dip below the touchdown height and rise again, a gait the NLP accepts and the
            # re-simulation refutes (an earlier touchdown).  Under a state-dependent law the
            # angle is the one the foot would land with at that instant.
            s_ev = ph.event_stance
            td, leg = self.td_law, plan.stances[s_ev].leg
            guard = []
            for k in range(1, len(nd_x) - 1):
                x = nd_x[k]
                th = (td.angle(x[2], x[3], hz.leg_par[leg], self.config.vbla_normalised)
                      if td.state_dependent else hz.theta_td[s_ev])
                guard.append(x[1] - ca.cos(th))
            B.constrain(f"swing foot above the ground until its touchdown, {label}",
                        ca.vertcat(*guard), 0.0, ca.inf)
        for pc in law.path_constraints:
            if pc.interior:
                law_path(pc)

    def _end_event(self, B: NLPBuilder, hz: _Horizon, ph, pm, c, xe, ze) -> None:
        """The event that ends a phase: touchdown, lift-off or apex."""
        cfg, plan, law, td = self.config, self.plan, self.law, self.td_law
        ev = plan.stances[ph.event_stance]
        ev_label = f"{EVENT_NAMES[ph.end_event]} of {ev.leg}, step {ph.step}"
        x_e, y_e, vx_e, vy_e = xe[0], xe[1], xe[2], xe[3]
        if ph.end_event == "TD":
            s = ph.event_stance
            th_td = hz.theta_td[s]
            if td.state_dependent:
                th = td.angle(vx_e, vy_e, hz.leg_par[ev.leg], cfg.vbla_normalised)
                B.constrain(ev_label + f" ({td.angle_label})", th_td - th)
            B.constrain(ev_label + " (height y = cos theta_td)", y_e - ca.cos(th_td))
            B.constrain(ev_label + " (descending, vy <= 0)", vy_e, -ca.inf, 0.0)
            if s not in hz.p_td:
                hz.p_td[s] = B.var(f"p_td:{s}")
            B.constrain(ev_label + " (heel position)", hz.p_td[s] - (x_e + ca.sin(th_td)))
            # the new leg must compress from touchdown on (else its spring would pull at once)
            pm_ds = phase_model(cfg.cop, 2)
            xd_ds = xe[:4]
            if law.is_differential:
                n = law.n_states
                xd_ds = ca.vertcat(xd_ds, xe[4:4 + n], *law.touchdown_states(hz.leg_par[ev.leg]))
            za_ds = ca.vertcat(ze, hz.p_td[s]) if pm.na else ca.SX(0, 1)
            c_ds = ca.vertcat(c, ca.vertcat(*self._consts(hz, s)))
            sp_new = pm_ds.cop_speed(xd_ds, za_ds, c_ds)[1]
            dx_new = x_e - hz.p_td[s]
            B.constrain(ev_label + " (new leg compressing)", dx_new * (vx_e - sp_new) + y_e * vy_e,
                        -ca.inf, 0.0)
        elif ph.end_event == "LO":
            j = ph.stances.index(ph.event_stance)
            cop_e = pm.cop(xe, ze, c)[j]
            sp_e = pm.cop_speed(xe, ze, c)[j]
            dx, l, theta = leg_geometry(x_e, y_e, cop_e)
            B.constrain(ev_label + " (l = 1)", l - 1)
            B.constrain(ev_label + " (leg lengthening)", (dx * (vx_e - sp_e) + y_e * vy_e) / l, 0.0, ca.inf)
            hz.cop_lo[ph.event_stance] = cop_e
            hz.theta_lo[ph.event_stance] = theta
        else:  # apex
            B.constrain(ev_label + " (vy = 0)", vy_e)
            ay = pm.ode(xe, ze, c)[3]
            B.constrain(ev_label + " (a maximum, ay <= 0)", ay, -ca.inf, 0.0)

    def _impose_periodicity(self, B: NLPBuilder, hz: _Horizon) -> None:
        """Periodicity at the apex (SPEC section 3: an independent set)."""
        cfg, plan, law = self.config, self.plan, self.law
        last, a0 = plan.last, plan.first
        pm1 = phase_model(cfg.cop, 1)
        c_last = ca.vertcat(*self._consts(hz, last))
        z_last = ca.vertcat(*[hz.za_end[last]]) if law.is_algebraic else ca.SX(0, 1)
        cop_end = pm1.cop(hz.xd_end, z_last, c_last)[0]
        c0 = ca.vertcat(*self._consts(hz, a0))
        z0 = hz.nodes[0].za[0]
        cop0 = pm1.cop(hz.nodes[0].xd[0], z0, c0)[0]
        dx0 = 0 - cop0
        dx_end = hz.xd_end[0] - cop_end
        per = [dx_end - dx0, hz.xd_end[1] - hz.y0]
        if law.vx_independent(cfg.symmetric):
            per.append(hz.xd_end[2] - hz.vx0)
        if law.is_differential:
            per.append(hz.xd_end[4:4 + law.n_states] - hz.law0)
        if self.td_law.state_dependent:
            per.append(hz.theta_td[last] - hz.theta_td[a0])
        B.constrain("periodicity at apex", ca.vertcat(*per))
        energy0 = pm1.energy(hz.nodes[0].xd[0], z0, c0)
        self._apex0 = {"y": hz.y0, "vx": hz.vx0, "dx": dx0, "energy": energy0, "law": hz.law0}
        self._first = (z0, c0, pm1)

    def _objective(self, B: NLPBuilder, hz: _Horizon) -> ca.SX:
        """Gait quantity (constraint, or kept close when free) and the keep-close term of the
        free parameters."""
        gq = hz.gait
        gait_val = hz.vx0 if self.gait_quantity == "apex_speed" else self._apex0["energy"]
        obj = ca.SX(0)
        if self.gait_free:
            obj += self.regularisation * ((gait_val - gq) / gq) ** 2
        else:
            B.constrain(f"gait quantity ({self.gait_quantity})", gait_val - gq)
        for key, given in self.param_given.items():
            scale = max(abs(PARAM_SPECS[key[0]].default), 0.1)
            obj += self.regularisation * ((hz.params[key] - given) / ca.fmax(ca.fabs(given), scale)) ** 2
        return obj

    def _build_evaluators(self, hz: _Horizon) -> None:
        """Numeric evaluators of everything a result needs, from x and p."""
        sym, plan = self.symbols, self.plan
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
        for ph, t in zip(plan.phases, hz.event_times):
            st = plan.stances[ph.event_stance]
            if ph.end_event == "TD":
                pval = hz.p_td[ph.event_stance]
            elif ph.end_event == "LO":
                pval = hz.cop_lo[ph.event_stance]
            else:
                j = ph.stances.index(ph.event_stance)
                pval = hz.nodes[ph.index].cop[-1][j]
            events += [t, pval]
            self._event_keys.append((st.leg, ph.end_event, ph.event_stance))
        self._eval_events = ca.Function("events", [self.x, self.p], [ca.vertcat(*events)])
        z0, c0, pm1 = self._first
        a0 = plan.first
        ap = self._apex0
        apex_state = [ap["dx"], ap["y"], ap["vx"], hz.nodes[0].cop[0][0] - hz.p_td[a0], hz.theta_td[a0],
                      pm1.cop_speed(hz.nodes[0].xd[0], z0, c0)[0]]
        self._eval_apex = ca.Function("apex", [self.x, self.p], [ca.vertcat(*apex_state)])
        legs = self.config.legs
        self._eval_params = ca.Function("params", [self.x, self.p],
                                        [ca.vertcat(*[hz.params[(n, l)] for n in self.param_names for l in legs])])

    # ------------------------------------------------------------------ storing
    #: Names of the CasADi Functions of :meth:`export` (the NLP ``nlp(x, p) -> (f, g)`` and the
    #: evaluators of :meth:`evaluate`), in their stored order.
    FUNCTIONS = ("nlp", "outputs", "events", "apex", "params")

    def export(self) -> tuple[list[ca.Function], dict[str, Any]]:
        """What :meth:`restore` needs to rebuild this NLP without transcribing it again: its
        CasADi Functions (:data:`FUNCTIONS`, serialisable with ``Function.save``) and plain
        JSON-able metadata (layout, bounds, output and event keys).  ValueError when the layout
        has an entry JSON cannot hold (an objective parameter with a key other than a string)."""
        nlp_fn = ca.Function("nlp", [self.x, self.p], [self.f, self.g], ["x", "p"], ["f", "g"])
        lay = self.layout
        for key, _, _ in lay.p_entries:
            if not isinstance(key.name, str):
                raise ValueError(f"NLP parameter {key!r}: only string keys can be stored")

        def sl(s: slice) -> list[int]:
            return [s.start, s.stop]

        meta = {
            "x_blocks": [list(b) for b in lay.x_blocks],
            "p_entries": [[k.kind, k.name, k.leg, start, n] for k, start, n in lay.p_entries],
            "groups": [list(g) for g in lay.groups],
            "phases": [[pb.index, pb.N, pb.nd, pb.na, sl(pb.X), sl(pb.Xc), sl(pb.Z), sl(pb.Zc)]
                       for pb in lay.phases],
            "lbx": self.lbx.tolist(), "ubx": self.ubx.tolist(),
            "lbg": self.lbg.tolist(), "ubg": self.ubg.tolist(),
            "out_keys": [list(k) for k in self._out_keys],
            "event_keys": [list(k) for k in self._event_keys],
        }
        return [nlp_fn, self._eval_outputs, self._eval_events, self._eval_apex, self._eval_params], meta

    @classmethod
    def restore(cls, functions: list[ca.Function], meta: dict[str, Any], config: ModelConfig,
                free: list[tuple[str, str]] = (), *, gait_quantity: str = "apex_speed",
                gait_free: bool = False, n_intervals: int | list[int] = 12, degree: int = 3,
                scheme: str = "legendre", first_leg: str | None = None,
                regularisation: float = 1.0, touchdown_guard: bool = False) -> "GaitNLP":
        """The NLP :meth:`export` described, for the same structure (the arguments of the
        constructor, without an objective hook).  It solves, evaluates and reports violations
        as a built one; it has no :attr:`symbols` (an objective or sensitivity needing them
        builds the NLP).  ValueError when the stored parts do not fit the structure."""
        self = cls.__new__(cls)
        self.config, self.law, self.td_law = config, config.cop_law, config.touchdown_law
        self.free = list(free)
        self.touchdown_guard = bool(touchdown_guard)
        self.gait_quantity, self.gait_free = gait_quantity, gait_free
        self.plan = phase_plan(config.legs, config.symmetric, first_leg)
        nph = len(self.plan.phases)
        self.n_intervals = [n_intervals] * nph if isinstance(n_intervals, int) else list(n_intervals)
        self.colloc = collocation(degree, scheme)
        self.regularisation = regularisation
        # the registered parameter names are part of the cache key (ocp/solve.py build_nlp)
        self.param_names = tuple(PARAM_NAMES)
        if len(functions) != len(cls.FUNCTIONS) or [fn.name() for fn in functions] != list(cls.FUNCTIONS):
            raise ValueError(f"stored NLP functions {[fn.name() for fn in functions]}, "
                             f"expected {list(cls.FUNCTIONS)}")
        self._solvers = {}
        nlp_fn, self._eval_outputs, self._eval_events, self._eval_apex, self._eval_params = functions
        self.x, self.p = nlp_fn.sx_in(0), nlp_fn.sx_in(1)
        self.f, self.g = nlp_fn(self.x, self.p)
        self.lbx, self.ubx = np.array(meta["lbx"], float), np.array(meta["ubx"], float)
        self.lbg, self.ubg = np.array(meta["lbg"], float), np.array(meta["ubg"], float)

        def sl(v: list[int]) -> slice:
            return slice(int(v[0]), int(v[1]))

        self.layout = VariableLayout(
            [Block(n, int(a), int(b)) for n, a, b in meta["x_blocks"]],
            [(ParamKey(kind, name, leg), int(start), int(n)) for kind, name, leg, start, n in meta["p_entries"]],
            [Group(n, int(a), int(b), k) for n, a, b, k in meta["groups"]],
            [PhaseBlocks(int(i), int(N), int(nd), int(na), sl(X), sl(Xc), sl(Z), sl(Zc))
             for i, N, nd, na, X, Xc, Z, Zc in meta["phases"]])
        if [pb.N for pb in self.layout.phases] != self.n_intervals \
                or self.lbx.size != self.x.numel() or self.lbg.size != self.g.numel():
            raise ValueError("stored NLP does not fit its structure (mesh or sizes differ)")
        self.phase_sizes = [{"N": pb.N, "nd": pb.nd, "na": pb.na} for pb in self.layout.phases]
        self._out_keys = [(n, l) for n, l in meta["out_keys"]]
        self._event_keys = [(l, k, s) for l, k, s in meta["event_keys"]]
        return self

    @property
    def symbols(self) -> GaitSymbols:
        """Symbolic handles of the NLP (objectives, sensitivities); a restored NLP has none."""
        try:
            return self.__dict__["symbols"]
        except KeyError:
            raise AttributeError("this GaitNLP was restored from the NLP cache and has no symbols; "
                                 "build it (GaitNLP(...)) for objectives or sensitivities") from None

    @symbols.setter
    def symbols(self, value: GaitSymbols) -> None:
        self.__dict__["symbols"] = value

    # ------------------------------------------------------------------ solving
    def solver(self, warm: bool = False, ipopt: dict | None = None) -> ca.Function:
        """The IPOPT solver (built once per option set, cached)."""
        key = ("warm" if warm else "cold") + repr(sorted((ipopt or {}).items()))
        if key not in self._solvers:
            opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                    "ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 300,
                    "ipopt.linear_solver": "mumps", "ipopt.mu_strategy": "adaptive",
                    # the solution inside the variables' own bounds (IPOPT relaxes them by
                    # bound_relax_factor 1e-8): a fitted d of the tan law came back as
                    # 0.35 + 1e-10 and its CASE was refused by the parameter's range
                    "ipopt.honor_original_bounds": "yes"}
            if warm:
                opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-9,
                             "ipopt.warm_start_bound_push": 1e-12, "ipopt.warm_start_slack_bound_push": 1e-12,
                             "ipopt.warm_start_mult_bound_push": 1e-12, "ipopt.mu_strategy": "monotone"})
            for k, v in (ipopt or {}).items():
                opts[k if "." in k or k in ("print_time",) else f"ipopt.{k}"] = v
            nlp = self.compiled or {"x": self.x, "p": self.p, "f": self.f, "g": self.g}
            if self.compiled is None and self._solvers and "ipopt.hessian_approximation" not in opts:
                # another option set: the derivatives the first solver derived, not derived
                # again (0.35 -> 0.08 s per solver at a fit's 1554 variables; the same graphs)
                first = next(iter(self._solvers.values()))
                opts.update({name: first.get_function(fn) for name, fn in self.DERIVATIVES.items()})
            self._solvers[key] = ca.nlpsol("gait", "ipopt", nlp, opts)
        return self._solvers[key]

    #: ``nlpsol`` options that take a derived function, and the name of that function in a solver.
    DERIVATIVES = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l"}

    #: A shared library of this NLP's functions and derivatives compiled from CasADi's C code
    #: (:func:`slipfit.ocp.nlpcache.compile_nlp` of :meth:`export`'s ``nlp``); when set,
    #: :meth:`solver` loads IPOPT's functions from it instead of deriving them again.
    compiled: str | None = None

    def parameter_vector(self, params, gait_value: float,
                         hook_values: dict[Hashable, Any] | None = None) -> np.ndarray:
        """NLP parameter vector from a :class:`~slipfit.models.params.Params` and hook values."""
        vals: list[float] = []
        hook_values = hook_values or {}
        for key, _, n in self.layout.p_entries:
            if key.kind in ("param", "given"):
                vals.append(params.get(key.name, key.leg))
            elif key.kind == "gait":
                vals.append(gait_value)
            elif key.kind == "data":
                vals += list(params.leg_data(key.name, key.leg))
            elif key.kind == "hook":
                if key.name not in hook_values:
                    raise ValueError(f"objective parameter {key.name!r} has no value")
                v = np.atleast_1d(np.asarray(hook_values[key.name], dtype=float)).ravel()
                if v.size < n:
                    raise ValueError(f"objective parameter {key.name!r} needs {n} values, got {v.size}")
                vals += [float(e) for e in v[:n]]
            else:  # pragma: no cover - layout keys are generated above
                raise RuntimeError(key)
        return np.array(vals, dtype=float)

    def block(self, name: str) -> slice:
        """Slice of the x block ``name`` (see :class:`VariableLayout` for the typed accessors)."""
        return self.layout.block(name)

    def has_block(self, name: str) -> bool:
        return self.layout.has_block(name)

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
        params = {n: {l: float(pv[i * 2 + j]) for j, l in enumerate(legs)} for i, n in enumerate(self.param_names)}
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
