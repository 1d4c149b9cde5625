"""Solving periodic gaits: build once, solve many, verify every solution by re-simulation.

``GaitProblem(case).solve()`` returns a :class:`GaitResult`; ``solve(case_dict)`` returns the SPEC
section 9 RESULT dict.  A result is ``"solved"`` only when the event-driven simulator, started from
the NLP's apex, is periodic to ``periodic_tol`` and its events agree with the NLP's to
``event_tol``; otherwise the status and message say which check failed.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from slipfit.models.case import ApexState, Case, parse_case
from slipfit.models.params import PARAM_SPECS, Params
from slipfit.models.schema import validate
from slipfit.models.simulate import Gait, event_mismatch, simulate
from slipfit.models.status import Status

from . import nlpcache
from .guess import initial_point
from .homotopy import homotopy_solve
from .phases import phase_plan
from .simguess import find_walking_start, guess_from_gait
from .transcription import GaitNLP, ObjectiveHook

#: Shooting intervals per phase a mesh may have (``n_intervals``, ``min_intervals``,
#: ``max_intervals``): one interval of the order-6 collocation already walks; 200 per phase
#: (about 1000 per stride) is 8x the automatic mesh of the stiffest thesis legs, and a solve there
#: takes minutes (100 per phase: 77 s for builtin:omega2, which then fails; measured).
MESH_LIMITS = (1, 200)

#: How far outside the verification tolerances a converged solve may be and still count as
#: :meth:`GaitProblem.converged` (the mesh's discretisation error, not a different gait).
NEAR_TOLERANCE = 100.0

SOLVED_IPOPT = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Feasible_Point_Found")  # all still verified
INFEASIBLE_IPOPT = ("Infeasible_Problem_Detected", "Restoration_Failed",
                    "Search_Direction_Becomes_Too_Small")


@dataclass(frozen=True)
class SolveOptions:
    """Discretisation, verification and solver settings.

    Parameters
    ----------
    n_intervals : int or None
        Shooting intervals per phase; None chooses them from the stiffness (see :func:`mesh_for`).
    degree, scheme : int, str
        Collocation integrator per interval (Legendre degree 3: order 6).
    intervals_per_period : float
        Auto mesh: intervals per leg-spring oscillation period 2 pi / sqrt(k~).
    max_refinements : int
        Mesh doublings tried when the re-simulation disagrees with the NLP (the error estimate).
    periodic_tol, event_tol : float
        Verification tolerances (SPEC/issue: 1e-6 and 1e-5).
    regularisation : float
        Weight of the keep-free-parameters-close-to-their-given-values term (relative squared
        change).  It selects one gait when the free quantities are under-determined; a fit with
        its own objective sets it small so the fitted values are not biased.
    touchdown_guard : bool
        Hold the swing foot above the ground, y >= cos(theta_td), at every interior node from the
        apex to its touchdown: SPEC sec. 3's touchdown is the FIRST descent of y to
        cos(theta_td), and without this guard a bouncing single support can dip below the
        touchdown height and rise again, which the NLP accepts and the re-simulation refutes
        (an earlier touchdown; e.g. predictions that slow a fitted fast walk down stalled at
        1.16 instead of 0.92 m/s).  The twin of "springs never pull" for lift-off.
    apex_ties : bool
        Accept an NLP apex inside a stride that ties in height with the re-simulation's (two
        maxima of y in one single support within ``event_tol``; SPEC sec. 3's apex is the
        highest, a tie has two): the orbit and its other events are still checked.
        Both are off by default for now: they move the path of a fit (measured: the independent
        walker's asymmetric omega2 recovery, 1e-8 without, 0.3 % and 1.5 % off with the guard /
        the tie rule), so the fits keep theirs until the stroke cohort's results are
        re-validated with them; predictions (:mod:`slipfit.fits.fitting.predict`) use both.
    ipopt : dict
        Extra IPOPT options (given ones replace the default: MUMPS' permuting scaling off, a
        weighted matching recomputed at every factorisation that on these KKT systems cost time
        and iterations: builtin:asymmetric_omega2 from its cold start 18 instead of 28 IPOPT
        iterations, IPOPT's part of a solve ~2x less on the built-in cases, issue #16).
    """

    n_intervals: int | None = None
    degree: int = 3
    scheme: str = "legendre"
    intervals_per_period: float = 6.0
    min_intervals: int = 8
    max_intervals: int = 120
    max_refinements: int = 2
    regularisation: float = 1.0
    periodic_tol: float = 1e-6
    event_tol: float = 1e-5
    touchdown_guard: bool = False
    apex_ties: bool = False
    ipopt: tuple = (("mumps_permuting_scaling", 0),)

    def __post_init__(self) -> None:
        lo, hi = MESH_LIMITS
        for name in ("n_intervals", "min_intervals", "max_intervals"):
            v = getattr(self, name)
            if v is not None and not lo <= v <= hi:
                raise ValueError(f"{name} = {v!r} shooting intervals per phase is outside {lo}-{hi} "
                                 f"(MESH_LIMITS: a finer mesh only costs time; the automatic mesh "
                                 f"uses {self.min_intervals}-{self.max_intervals})")
        if self.degree < 1:
            raise ValueError(f"degree = {self.degree!r} must be >= 1")
        if self.max_refinements < 0:
            raise ValueError(f"max_refinements = {self.max_refinements!r} must be >= 0")

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any] | None) -> "SolveOptions":
        validate(raw or {}, "solve_options")
        raw = dict(raw or {})
        if "ipopt" in raw:
            raw["ipopt"] = tuple(sorted(dict(raw["ipopt"]).items()))
        return cls(**raw)


def mesh_for(params: Params, durations: list[float], opts: SolveOptions) -> list[int]:
    """Intervals per phase from the stiffest leg: ``intervals_per_period`` per 2 pi/sqrt(k~)."""
    if opts.n_intervals is not None:
        return [int(opts.n_intervals)] * len(durations)
    kmax = max(params.values["k"].values())
    knl = max(abs(v) for v in params.values["k_nl"].values())
    omega = math.sqrt(kmax + knl * 0.01)
    out = []
    for T in durations:
        n = math.ceil(opts.intervals_per_period * T * omega / (2 * math.pi) * 2)
        out.append(int(min(max(n, opts.min_intervals), opts.max_intervals)))
    return out


_NLP_CACHE: dict[tuple, GaitNLP] = {}


def build_nlp(case: Case, free: list[tuple[str, str]], gait_free: bool, mesh: list[int],
              opts: SolveOptions, hook: ObjectiveHook | None = None, hook_key: Any = None) -> GaitNLP:
    """A cached :class:`GaitNLP` for this structure (laws, free set, mesh, hook, and the
    registered parameter names: an NLP declares every registered parameter, so one built while a
    user's law was registered must not serve a case after the law is unregistered).  Not in this
    process's cache, it is loaded from the disk cache or built and stored there
    (:func:`slipfit.ocp.nlpcache.cached_nlp`; ``nlp.cache_note`` says why it was not used)."""
    first = case.apex.leg if case.apex is not None else case.config.legs[0]
    kw = dict(gait_quantity=case.gait_quantity, gait_free=bool(gait_free),
              n_intervals=[int(n) for n in mesh], degree=int(opts.degree), scheme=opts.scheme,
              first_leg=first, regularisation=float(opts.regularisation),
              touchdown_guard=bool(opts.touchdown_guard))
    key = (case.config, tuple(free), hook_key if hook is not None else None, tuple(PARAM_SPECS),
           *((k, tuple(v) if isinstance(v, list) else v) for k, v in kw.items()))
    nlp = _NLP_CACHE.get(key)
    if nlp is None:
        structure = None  # the disk cache (slipfit.ocp.nlpcache): no hook, built-in laws only
        if hook is None and nlpcache.storable(case.config):
            structure = {"config": case.config.to_dict(), "free": [list(f) for f in free], **kw,
                         "param_names": list(PARAM_SPECS)}
        nlp = nlpcache.cached_nlp(
            structure, lambda: GaitNLP(case.config, free, objective_hook=hook, **kw),
            lambda functions, meta: GaitNLP.restore(functions, meta, case.config, free, **kw))
        if len(_NLP_CACHE) > 64:
            _NLP_CACHE.pop(next(iter(_NLP_CACHE)))
        _NLP_CACHE[key] = nlp
    return nlp


@dataclass
class GaitResult:
    """A solved (or failed) gait with everything needed to inspect, re-solve or store it.

    ``to_dict()`` gives exactly the SPEC section 9 RESULT (plus a few extra keys)."""

    status: Status
    message: str
    case: Case
    params: Params
    apex: ApexState | None = None
    gait: Gait | None = None
    nlp_values: dict[str, Any] | None = None
    iterations: int = 0
    wall_s: float = 0.0
    event_error: float | None = None
    periodicity_residual: float | None = None
    mesh: list[int] = field(default_factory=list)
    nlp: GaitNLP | None = field(default=None, repr=False)
    x: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)
    objective: float | None = None
    notes: list[str] = field(default_factory=list)
    ipopt_wall_s: float = 0.0
    #: the verification's tolerances (SolveOptions.event_tol / periodic_tol) where it ran
    event_tol: float | None = None
    periodic_tol: float | None = None
    #: where the initial guess came from: "warm" (a result), "given" (the caller's gait), or
    #: the source of :func:`slipfit.ocp.simguess.find_walking_start` ("apex", "atlas", "scan")
    guess: str = ""

    @property
    def solved(self) -> bool:
        return self.status == Status.SOLVED

    def verification(self) -> dict[str, Any]:
        """The re-simulation check: its errors against the tolerances it was held to
        (``event_tol`` on event times and positions, ``periodic_tol`` on the state after one
        stride), and what it cost: the integrator (method, rtol, atol), the steps simulated,
        its wall time (s) and right-hand-side evaluations."""
        out: dict[str, Any] = {"event_error": self.event_error,
                               "periodicity_residual": self.periodicity_residual,
                               "event_tol": self.event_tol, "periodic_tol": self.periodic_tol}
        g = self.gait
        if g is not None:
            out.update(method=g.method, rtol=g.rtol, atol=g.atol, steps=g.steps, wall_s=g.wall_s,
                       n_rhs=g.n_rhs)
        return out

    def to_dict(self) -> dict[str, Any]:
        sim = self.gait.to_dict(self.case.scale) if self.gait is not None and self.gait.ok else None
        out: dict[str, Any] = {
            "status": str(self.status),
            "message": self.message,
            "params": self.params.to_dict(),
            "apex": self.apex.to_dict() if self.apex is not None else None,
            "events": sim["events"] if sim else [],
            "outputs": sim["outputs"] if sim else None,
            "periodicity_residual": self.periodicity_residual,
            "solver": {"iterations": self.iterations, "wall_s": self.wall_s,
                       "ipopt_wall_s": self.ipopt_wall_s, "objective": self.objective,
                       "initial_guess": self.guess,
                       "mesh": list(self.mesh)},
            "model": self.case.config.to_dict(),
            "free": list(self.case.free),
            "verification": self.verification(),
            "nlp": self.nlp_values,
            "notes": list(self.notes),
            "case": self.case.raw,
        }
        if self.case.scale is not None:
            out["outputs_si"] = sim.get("outputs_si") if sim else None
        return out


def _apex_tie(ev: dict, sim_apex: dict, gait: Gait, tol: float) -> bool:
    """Whether the NLP's apex ``ev`` (an interior APEX event) and the re-simulation's apex of
    that step, at another time, are two maxima of y of the same height on the re-simulated
    trajectory: at the NLP's apex time vy = 0 and y equals the simulated apex height, both
    within ``tol`` (the verification's event tolerance; the NLP holds "the apex is the
    highest" at its nodes, a maximum between them may exceed it by the discretisation error).
    SPEC sec. 3's apex is the highest maximum; for a tie either is, and the NLP's is then a
    Poincare section of the same orbit (which SPEC sec. 3 allows inside an NLP); the RESULT's
    events come from the re-simulation."""
    t = float(ev["t"])
    for ph in gait.phases:
        t0, t1 = ph.span
        if t0 <= t <= t1 and ph.kind == "SS":
            xd = np.asarray(ph.at(t)["xd"], float).ravel()
            return abs(xd[3]) <= tol and abs(xd[1] - float(sim_apex["y"])) <= tol
    return False


def _event_error(nlp_events: list[dict], gait: Gait, tol: float, ties: bool = False) -> float:
    """:func:`slipfit.models.simulate.event_mismatch` of the NLP's events against the
    re-simulation's; with ``ties``, an interior apex of the NLP that ties with the simulated one
    (:func:`_apex_tie` within ``tol``) is left out of the comparison."""
    sim = [e for e in gait.events if e["t"] > 1e-12]
    sim_apex = [e for e in sim if e["kind"] == "APEX"]
    nlp_apex = [e for e in nlp_events if e["kind"] == "APEX"]
    keep = list(nlp_events)
    for k, ev in (enumerate(nlp_apex[:-1]) if ties else ()):   # the last apex closes the stride
        if k < len(sim_apex) and sim_apex[k]["leg"] == ev["leg"] \
                and abs(sim_apex[k]["t"] - ev["t"]) > tol and _apex_tie(ev, sim_apex[k], gait, tol):
            keep.remove(ev)
    return event_mismatch(keep, sim)


class GaitProblem:
    """One periodic-gait problem: laws, free set and objective fixed; values change per solve.

    Parameters
    ----------
    case : dict or Case
        A SPEC section 9 CASE.
    objective_hook : callable, optional
        ``hook(symbols) -> casadi.SX`` added to the objective (fitting layer).
    hook_key : hashable, optional
        Identifies the hook's structure for the NLP cache.
    options : SolveOptions or dict, optional
    """

    def __init__(self, case: Mapping[str, Any] | Case, *, objective_hook: ObjectiveHook | None = None,
                 hook_key: Any = None, options: SolveOptions | Mapping[str, Any] | None = None) -> None:
        self.case = case if isinstance(case, Case) else parse_case(case)
        self.options = options if isinstance(options, SolveOptions) else SolveOptions.from_dict(options)
        self.hook, self.hook_key = objective_hook, hook_key
        c = self.case
        if c.gait_quantity is None:
            if c.apex is None:
                raise ValueError("the CASE needs apex_speed or energy")
            c = replace(c, gait_quantity="apex_speed", gait_value=c.apex.vx)
            self.case = c
        self.free = c.free_params()
        for name, leg in self.free:
            lo, hi = PARAM_SPECS[name].fit_bounds
            v = c.params.get(name, leg)
            if not lo <= v <= hi:
                raise ValueError(f"start value of free parameter {name}.{leg} = {v!r} is outside its "
                                 f"bounds [{lo}, {hi}]")
        self.plan = phase_plan(c.config.legs, c.config.symmetric,
                               c.apex.leg if c.apex is not None else c.config.legs[0])
        self.gait_free = c.gait_quantity in c.free
        self.notes: list[str] = []
        if c.config.cop_law.vx_independent(c.config.symmetric) and not self.free and not self.gait_free:
            self.gait_free = True
            kind = "asymmetric gait with a moving COP" if not c.config.symmetric else \
                f"symmetric gait of the {c.config.cop} law (not reversible)"
            self.notes.append(f"{kind}: vx periodicity is independent, so "
                              f"{c.gait_quantity} was freed (kept closest to {c.gait_value:g})")

    # ------------------------------------------------------------------
    def _walking_start(self, params: Params, gait_value: float | None = None, *,
                       use_atlas: bool = True) -> tuple[Gait | None, str, str]:
        """A forward simulation that walks over the NLP horizon (or None), the report, and
        where it came from (:func:`slipfit.ocp.simguess.find_walking_start`)."""
        c = self.case
        gv = c.gait_value if gait_value is None else gait_value
        kw = {c.gait_quantity: gv}
        return find_walking_start(c.config, params, 1 if c.config.symmetric else 2,
                                  leg=c.apex.leg if c.apex is not None else c.config.legs[0],
                                  apex_speed=kw.get("apex_speed"), energy=kw.get("energy"),
                                  apex=c.apex, use_atlas=use_atlas)

    def converged(self, result: GaitResult) -> bool:
        """``result`` is solved, or IPOPT converged and its re-simulation walks the same gait,
        missing this problem's verification tolerances by at most :data:`NEAR_TOLERANCE` times
        (a mesh a little too coarse): good as a warm start, never returned as solved."""
        if result.solved:
            return True
        opts = self.options
        return (result.status == Status.FAILED_VERIFICATION and result.gait is not None and result.gait.ok
                and result.event_error is not None and result.periodicity_residual is not None
                and result.event_error <= NEAR_TOLERANCE * opts.event_tol
                and result.periodicity_residual <= NEAR_TOLERANCE * opts.periodic_tol)

    def warm_point(self, gait: Gait, params: Params | None = None,
                   mesh: list[int] | None = None) -> GaitResult:
        """An unsolved starting point (status ``"guess"``): ``gait`` (simulated) interpolated
        onto ``mesh`` (intervals per phase; default: the mesh this problem would choose for it).
        Use it as ``warm`` of :meth:`solve` to start on another mesh than a result's."""
        c = self.case
        params = params or c.params
        guess = guess_from_gait(gait, self.plan)
        if mesh is None:
            mesh = mesh_for(params, [p.T for p in guess.phases], self.options)
        mesh = [min(int(n), self.options.max_intervals) for n in mesh]
        nlp = build_nlp(c, self.free, self.gait_free, mesh, self.options, self.hook, self.hook_key)
        return GaitResult(Status.GUESS, "starting point from a simulated gait", c, params, gait=gait,
                          mesh=list(mesh), nlp=nlp, x=initial_point(nlp, guess, params))

    def warm_vector(self, x: np.ndarray, params: Params, mesh: list[int]) -> GaitResult:
        """An unsolved starting point (status ``"guess"``) from ``x``, a point of this problem's
        NLP on ``mesh`` (e.g. the solution of a neighbouring map point, shipped from another
        process: no re-simulation and interpolation as in :meth:`warm_point`).  ValueError if
        ``x`` does not have the NLP's size."""
        mesh = [int(n) for n in mesh]
        nlp = build_nlp(self.case, self.free, self.gait_free, mesh, self.options, self.hook,
                        self.hook_key)
        x = np.asarray(x, dtype=float).ravel()
        if x.size != nlp.lbx.size:
            raise ValueError(f"x has {x.size} values; the NLP on mesh {mesh} has {nlp.lbx.size}")
        return GaitResult(Status.GUESS, "starting point from a solved NLP vector", self.case,
                          params, mesh=mesh, nlp=nlp, x=x.copy())

    def refined(self, result: GaitResult, gait_value: float, *,
                hook_values: dict[str, Any] | None = None,
                ipopt: Mapping[str, Any] | None = None) -> GaitResult:
        """``result`` (converged; its re-simulation walks) solved again on a mesh twice as fine,
        from its re-simulated gait and parameters, without further refinement."""
        finer = self.warm_point(result.gait, result.params, [2 * m for m in result.mesh])
        return self.solve(result.params, gait_value, warm=finer, hook_values=hook_values,
                          ipopt=ipopt, refinements=0)

    def solve(self, params: Params | None = None, gait_value: float | None = None, *,
              warm: GaitResult | None = None, hook_values: dict[str, Any] | None = None,
              guess_gait: Gait | None = None, warm_duals: bool = True,
              homotopy: bool = True, ipopt: Mapping[str, Any] | None = None,
              refinements: int | None = None, use_atlas: bool = True) -> GaitResult:
        """Solve for ``params`` (default: the case's) and ``gait_value``.

        ``warm``: start from that result (primal and, with ``warm_duals``, dual values and IPOPT's
        warm-start options).  Without ``warm``, the guess is a forward simulation; if the solve
        then fails, ``homotopy`` continues from an easier gait of the same laws (see
        :func:`slipfit.ocp.homotopy.homotopy_solve`).  ``ipopt``: IPOPT options for this
        solve only (on top of the problem's), e.g. a tighter ``max_wall_time``.  ``refinements``:
        mesh doublings allowed for this solve (default: the options' ``max_refinements``; 0 for
        an exploratory solve whose result is only a warm start, see :meth:`converged`).
        ``use_atlas``: a cold start from the nearest atlas gait (:mod:`slipfit.ocp.atlas`), the
        apex-height scan if that fails; False: the scan only.
        """
        res = self.solve_once(params, gait_value, warm=warm, hook_values=hook_values,
                          guess_gait=guess_gait, warm_duals=warm_duals, ipopt=ipopt,
                          refinements=refinements, use_atlas=use_atlas)
        if not res.solved and res.guess == "atlas":
            # the atlas start did not lead to a verified gait: the apex-height scan's start
            scan = self.solve_once(params, gait_value, hook_values=hook_values, ipopt=ipopt,
                                   refinements=refinements, use_atlas=False)
            scan.notes.append(f"from the atlas start: {res.status} ({res.message})"
                              + ("; solved from the apex-height scan's start instead" if scan.solved else ""))
            scan.wall_s += res.wall_s
            res = scan
        if res.solved or warm is not None or not homotopy:
            return res
        alt = homotopy_solve(self, params or self.case.params,
                             self.case.gait_value if gait_value is None else gait_value, hook_values,
                             use_atlas=use_atlas)
        if alt is not None and alt.solved:
            alt.notes.append(f"direct solve: {res.status} ({res.message}); solved by homotopy")
            alt.wall_s += res.wall_s
            return alt
        return res

    def solve_once(self, params: Params | None = None, gait_value: float | None = None, *,
                   warm: GaitResult | None = None, hook_values: dict[str, Any] | None = None,
                   guess_gait: Gait | None = None, warm_duals: bool = True,
                   ipopt: Mapping[str, Any] | None = None, refinements: int | None = None,
                   use_atlas: bool = True) -> GaitResult:
        """:meth:`solve` without the homotopy fallback (mesh refinement included).

        ``use_atlas``: start a cold solve from the nearest atlas gait (False: apex-height scan)."""
        c = self.case
        params = params or c.params
        gv = c.gait_value if gait_value is None else gait_value
        t_start = time.perf_counter()
        notes = list(self.notes)
        opts = self.options
        x0 = lam_x0 = lam_g0 = None
        if warm is not None and warm.x is not None and warm.nlp is not None:
            nlp, mesh = warm.nlp, warm.mesh
            x0, lam_x0, lam_g0 = warm.x, warm.lam_x, warm.lam_g
            guess = None
            if not warm_duals:
                lam_x0 = lam_g0 = None
            gait0 = warm.gait
            source = "warm"
        else:
            gait0, source = guess_gait, "given"
            if gait0 is None:
                gait0, report, source = self._walking_start(params, gv, use_atlas=use_atlas)
                notes.append(report)
                if gait0 is None:
                    return GaitResult(Status.INFEASIBLE, f"no initial guess: {report}", c, params,
                                      wall_s=time.perf_counter() - t_start, notes=notes, guess=source)
            guess = guess_from_gait(gait0, self.plan)
            mesh = mesh_for(params, [p.T for p in guess.phases], opts)
            nlp = build_nlp(c, self.free, self.gait_free, mesh, opts, self.hook, self.hook_key)
        iterations = 0
        ipopt_wall = 0.0
        n_refine = opts.max_refinements if refinements is None else max(int(refinements), 0)
        for attempt in range(n_refine + 1):
            pvec = nlp.parameter_vector(params, gv, hook_values)
            if x0 is None:
                if guess is None:
                    guess = guess_from_gait(gait0, nlp.plan)
                x0 = initial_point(nlp, guess, params)
            warm_run = lam_x0 is not None
            solver = nlp.solver(warm=warm_run, ipopt={**dict(opts.ipopt), **dict(ipopt or {})})
            args = dict(x0=x0, p=pvec, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
            if warm_run:
                args.update(lam_x0=lam_x0, lam_g0=lam_g0)
            t_ip = time.perf_counter()
            sol = solver(**args)
            ipopt_wall += time.perf_counter() - t_ip
            stats = solver.stats()
            iterations += int(stats.get("iter_count", 0))
            x = np.array(sol["x"]).ravel()
            g = np.array(sol["g"]).ravel()
            values = nlp.evaluate(x, pvec)
            sparams = params.with_values(values["params"])
            status_ipopt = stats.get("return_status", "unknown")
            note = getattr(nlp, "cache_note", None)  # the disk cache could not be used: why
            if note and note not in notes:
                notes.append(note)
            common = dict(case=c, params=sparams, iterations=iterations, mesh=list(mesh), nlp=nlp, x=x,
                          lam_x=np.array(sol["lam_x"]).ravel(), lam_g=np.array(sol["lam_g"]).ravel(),
                          objective=float(sol["f"]), nlp_values={k: values[k] for k in ("outputs", "events")},
                          notes=notes, ipopt_wall_s=ipopt_wall, guess=source,
                          event_tol=opts.event_tol, periodic_tol=opts.periodic_tol)
            if status_ipopt not in SOLVED_IPOPT:
                viol = nlp.violations(g)
                where = "; ".join(f"{n} (by {v:.2e})" for n, v in viol[:4]) or "no constraint group violated"
                status = Status.INFEASIBLE if status_ipopt in INFEASIBLE_IPOPT else Status.NOT_CONVERGED
                return GaitResult(status, f"IPOPT: {status_ipopt}; violated: {where}",
                                  wall_s=time.perf_counter() - t_start, **common)
            ap = values["apex"]
            apex = ApexState(ap["leg"], ap["dx"], ap["y"], ap["vx"], ap["cop_progress"],
                             ap["cop_speed"], ap["theta_td"])
            gait = simulate(c.config, sparams, apex, 2)
            ev_err = (_event_error(values["events"], gait, opts.event_tol, opts.apex_ties)
                      if gait.ok else math.inf)
            per = gait.periodicity_residual() if gait.ok else None
            if gait.ok and ev_err <= opts.event_tol and per is not None and per <= opts.periodic_tol:
                return GaitResult(Status.SOLVED, f"solved and verified (IPOPT {status_ipopt}, {iterations} "
                                  f"iterations; re-simulation: periodic to {per:.1e}, events to {ev_err:.1e})",
                                  apex=apex, gait=gait, event_error=ev_err, periodicity_residual=per,
                                  wall_s=time.perf_counter() - t_start, **common)
            failed = []
            if not gait.ok:
                failed.append(f"the re-simulation from the NLP's apex fell: {gait.status}")
            elif not ev_err <= opts.event_tol:
                failed.append(f"events differ from the NLP's by {ev_err:.2e} > {opts.event_tol:g}")
            if gait.ok and (per is None or per > opts.periodic_tol):
                failed.append(f"re-simulation not periodic: residual {per:.2e} > {opts.periodic_tol:g}")
            last = GaitResult(Status.FAILED_VERIFICATION, "; ".join(failed), apex=apex, gait=gait,
                              event_error=ev_err, periodicity_residual=per,
                              wall_s=time.perf_counter() - t_start, **common)
            if attempt == n_refine or min(mesh) >= opts.max_intervals \
                    or (not gait.ok and gait0 is None):
                return last
            # error estimate failed: refine the mesh and re-solve from the re-simulated gait
            mesh = [min(2 * n, opts.max_intervals) for n in mesh]
            notes.append(f"mesh refined to {mesh} ({failed[0]})")
            nlp = build_nlp(c, self.free, self.gait_free, mesh, opts, self.hook, self.hook_key)
            if gait.ok:
                gait0, guess = gait, None  # the re-simulated gait is the better guess
            x0 = lam_x0 = lam_g0 = None
        return last  # pragma: no cover


def solve(case: Mapping[str, Any], **options: Any) -> dict[str, Any]:
    """Solve a SPEC section 9 CASE; return the RESULT dict (``status`` says what failed, if anything).

    Keyword options are :class:`SolveOptions` fields.  Invalid input gives status
    ``"invalid_input"`` with the error message.
    """
    try:
        problem = GaitProblem(case, options=options)
        result = problem.solve()
    except ValueError as exc:  # also input found invalid while solving (an apex the laws cannot start)
        return {"status": str(Status.INVALID_INPUT), "message": str(exc), "params": None, "apex": None,
                "events": [], "outputs": None, "periodicity_residual": None,
                "solver": {"iterations": 0, "wall_s": 0.0}}
    out = result.to_dict()
    if problem.case.warnings:  # plausibility warnings of the input (slipfit.models.plausibility)
        out["input_warnings"] = [dict(w) for w in problem.case.warnings]
    return out
