"""Seeded multistart of a fit: quasi-random starts, each solved and verified.

Starts: start 0 is the template gait continued to the data (:mod:`slipfit.fits.fitting.startgait`;
if that fails, the given start values from a forward-simulation guess);
start 1 the given start values (after a solved template start: from their own forward-simulation
guess, capped by :data:`~slipfit.fits.fitting.options.OWN_START_IPOPT`, and only if that fails
from the best trajectory; a start seeded from the best trajectory stays on its branch of gaits:
on an asymmetric omega2 subject with two periodic gaits of the true parameters, start 0 ended on
the other one, apex speed 0.21 against 0.30, objective 0.15, and the given start 0.30 seeded from
it went back there); the others a scrambled Sobol (or Halton) sequence seeded with
``seed`` over the free parameters' bounds (k~ and other positive scale parameters log-uniform).
Same seed, same starts, same answer.

Each later start is solved with the fit objective from the best solved trajectory so far
(interpolated onto the fit's own mesh if the best needed a finer one), with its own parameter
values (a cold IPOPT start, capped: :data:`~slipfit.fits.fitting.options.SEEDED_START_IPOPT`).  A start that converges there but
misses the verification is refined and verified if its objective beats the best; otherwise it is
recorded ``"unverified"`` with its objective (a worse local optimum is not worth the finer mesh).
With ``fallback`` a failed start is retried from a forward-simulation guess of its own
parameters.  A start that fails is recorded with the reason.

The NLP's keep-close-to-the-start regularisation is negligible in a fit
(``slipfit.fits.fitting.options.FIT_REGULARISATION``), so a solved start needs no refinement.
Every start's record lists its solves with the IPOPT options each ran with (``solves``).
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np

from slipfit.models.params import Params
from slipfit.models.status import Status

from .options import FIT_USE_ATLAS, OWN_START_IPOPT, SEEDED_START_IPOPT, SolveLog
from .startgait import first_start, next_gait_value

LOG_UNIFORM = ("k",)

@dataclass
class FreeVar:
    """One free quantity of a fit: a model parameter (name, leg) or the apex speed."""

    label: str                  # "k.MP", "td_angle" (symmetric), "apex_speed"
    name: str
    leg: str | None
    lower: float
    upper: float
    log: bool
    start: float


@dataclass
class StartRecord:
    """Outcome of one start."""

    index: int
    start: dict[str, float]
    status: Status
    objective: float | None = None
    values: dict[str, float] | None = None
    reason: str = ""
    wall_s: float = 0.0
    iterations: int = 0
    fallback: bool = False
    result: Any = field(default=None, repr=False)
    solves: list[dict[str, Any]] = field(default_factory=list)
    """``[{"solve": what, "ipopt": options}]``: every solve of the fit NLP this start made, with
    the IPOPT options it ran with (:class:`~slipfit.fits.fitting.options.SolveLog`)."""
    solver_status: Status | None = None
    """A failed start: the SPEC status of its last solve (None: it never reached the solver)."""

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "start": dict(self.start), "status": str(self.status),
                "objective": self.objective, "values": self.values, "reason": self.reason,
                "wall_s": self.wall_s, "iterations": self.iterations, "fallback": self.fallback,
                "solves": [{"solve": e["solve"], "ipopt": dict(e["ipopt"])} for e in self.solves],
                "solver_status": None if self.solver_status is None else str(self.solver_status)}


def sample_starts(free: Sequence[FreeVar], n: int, seed: int = 0, method: str = "sobol") -> np.ndarray:
    """(n, d) start values: row 0 the given starts, rows 1.. quasi-random within the bounds."""
    d = len(free)
    rows = [np.array([f.start for f in free], float)]
    if n > 1 and d:
        from scipy.stats import qmc  # here: scipy.stats takes ~1 s to import (slipfit.fits)

        if method == "sobol":
            eng = qmc.Sobol(d, scramble=True, seed=seed)
        elif method == "halton":
            eng = qmc.Halton(d, scramble=True, seed=seed)
        else:
            raise ValueError(f"start_method = {method!r}; choose 'sobol' or 'halton'")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            u = eng.random(n - 1)
        for r in u:
            row = []
            for f, ui in zip(free, r):
                if f.log and f.lower > 0:
                    row.append(math.exp(math.log(f.lower) + ui * (math.log(f.upper) - math.log(f.lower))))
                else:
                    row.append(f.lower + ui * (f.upper - f.lower))
            rows.append(np.array(row))
    elif n > 1:
        rows += [rows[0].copy() for _ in range(n - 1)]
    return np.array(rows[:n])


def _params_with(base: Params, free: Sequence[FreeVar], values: Sequence[float], symmetric: bool) -> tuple[Params, float | None]:
    upd: dict[str, dict[str, float]] = {}
    va = None
    for f, v in zip(free, values):
        if f.name == "apex_speed":
            va = float(v)
            continue
        legs = base.legs if (symmetric or f.leg is None) else (f.leg,)
        for leg in legs:
            upd.setdefault(f.name, {})[leg] = float(v)
    return base.replace(upd), va


def free_values(result, free: Sequence[FreeVar]) -> dict[str, float]:
    """The values of the free quantities ``free`` in a solved ``result`` (label -> value)."""
    out = {}
    for f in free:
        if f.name == "apex_speed":
            out[f.label] = float(result.apex.vx)
        else:
            out[f.label] = float(result.params.get(f.name, f.leg or result.params.legs[0]))
    return out


def _seed_from(base, nlp_free: Sequence[tuple[str, str]], free: Sequence[FreeVar], values) -> Any:
    """A copy of solved ``base`` whose x has the start's parameter values (cold IPOPT start)."""
    nlp = base.nlp
    lay = nlp.layout
    x = np.array(base.x, float).copy()
    for f, v in zip(free, values):
        if f.name == "apex_speed":
            x[lay.apex_vx] = v
            continue
        for (name, leg) in nlp_free:
            if name == f.name and (f.leg is None or leg == f.leg):
                x[lay.param(name, leg)] = v
    x = np.clip(x, nlp.lbx, nlp.ubx)
    return replace(base, x=x, lam_x=None, lam_g=None)


def _rel_change(a: dict[str, float], b: dict[str, float]) -> float:
    return max((abs(a[k] - b[k]) / max(abs(b[k]), 1e-3) for k in a), default=0.0)


def solve_start(problem, objective, free: Sequence[FreeVar], values, base_params: Params, *,
                base=None, fallback: bool = False, index: int = 0, gait_default: float | None = None,
                best_objective: float = math.inf, log: SolveLog | None = None,
                scan_ipopt: dict[str, Any] | None = None) -> StartRecord:
    """Solve one start (see the module docstring); returns its :class:`StartRecord`.

    A start seeded from ``base`` is explored on ``base``'s mesh with :data:`SEEDED_START_IPOPT`;
    one that converges there without passing the verification is refined (and verified) only if
    its objective beats ``best_objective``: a worse optimum is not worth the finer mesh.
    ``log`` (default: a new one) records the solves; the record's ``solves`` are its entries.
    ``scan_ipopt``: IPOPT caps of the solve from the start's own guess scan, which then runs
    without the ocp layer's homotopy and mesh refinements (an exploration; default: uncapped,
    with both)."""
    t0 = time.perf_counter()
    log = log if log is not None else SolveLog()
    hv = objective.hook_values()
    sym = problem.case.config.symmetric
    start = {f.label: float(v) for f, v in zip(free, values)}
    try:
        params, va = _params_with(base_params, free, values, sym)
    except ValueError as exc:
        return StartRecord(index, start, Status.FAILED, reason=f"invalid start: {exc}",
                           wall_s=time.perf_counter() - t0, solves=log.entries)
    gv = va if va is not None else gait_default
    reasons = []
    used_fallback = False
    r = None
    iters = 0
    if base is not None:
        r = log.solve(problem, "seeded start", params, gv,
                      warm=_seed_from(base, problem.free, free, values), hook_values=hv,
                      ipopt=SEEDED_START_IPOPT, refinements=0)
        iters += r.iterations
        if not r.solved and problem.converged(r):
            obj = float(r.objective) / objective.scale
            if obj < best_objective:
                coarse = r
                r = log.refined(problem, "seeded start on a finer mesh", coarse,
                                next_gait_value(problem, coarse, gv), hook_values=hv)
                iters += r.iterations
                if not r.solved:
                    reasons.append(f"converged on the fit mesh (objective {obj:.4g}, re-simulation "
                                   f"periodic to {coarse.periodicity_residual:.1e}); refined: "
                                   f"{r.status}: {r.message}")
            else:  # a worse local optimum: recorded, not refined, so not verified
                return StartRecord(index, start, Status.UNVERIFIED, obj, free_values(r, free),
                                   reason=f"converged on the fit mesh to objective {obj:.4g}, not "
                                   f"below the best {best_objective:.4g}, so not refined: {r.message}",
                                   iterations=iters, wall_s=time.perf_counter() - t0,
                                   solves=log.entries)
        elif not r.solved:
            reasons.append(f"from the best trajectory: {r.status}: {r.message}")
    if r is None or (not r.solved and fallback):
        used_fallback = base is not None
        r = log.solve(problem, "guess-scan fallback" if used_fallback else "from the guess scan",
                      params, gv, hook_values=hv, use_atlas=FIT_USE_ATLAS,
                      **({} if used_fallback or scan_ipopt is None
                         else {"ipopt": scan_ipopt, "homotopy": False, "refinements": 0}))
        iters += r.iterations
        if not r.solved:
            reasons.append(f"{'guess-scan fallback' if used_fallback else 'from the guess scan'}: "
                           f"{r.status}: {r.message}")
    if not r.solved:
        return StartRecord(index, start, Status.FAILED, reason="; then ".join(reasons), iterations=iters,
                           wall_s=time.perf_counter() - t0, fallback=used_fallback,
                           solves=log.entries, solver_status=Status(r.status))
    return _solved_record(objective, free, r, index, start, t0, iters, log, used_fallback)


def _solved_record(objective, free: Sequence[FreeVar], r, index: int, start: dict[str, float],
                   t0: float, iters: int, log: SolveLog, used_fallback: bool = False) -> StartRecord:
    """The record of a solved start."""
    return StartRecord(index, start, Status.SOLVED, float(r.objective) / objective.scale,
                       free_values(r, free), reason=r.message, iterations=iters,
                       wall_s=time.perf_counter() - t0, fallback=used_fallback, result=r,
                       solves=log.entries)


def distinct_optima(records: Sequence[StartRecord], free: Sequence[FreeVar], rel_tol: float = 1e-3) -> list[dict[str, Any]]:
    """Solved starts grouped into distinct local optima (relative parameter distance), best first."""
    solved = sorted([r for r in records if r.status == Status.SOLVED], key=lambda r: r.objective)
    optima: list[dict[str, Any]] = []
    for r in solved:
        for o in optima:
            if _rel_change(r.values, o["values"]) < rel_tol * 10:
                o["starts"].append(r.index)
                break
        else:
            optima.append({"objective": r.objective, "values": dict(r.values), "starts": [r.index]})
    return optima


def run_multistart(problem, objective, free: Sequence[FreeVar], base_params: Params, *, n_starts: int = 8,
                   seed: int = 0, method: str = "sobol", base=None, fallback: bool = False,
                   gait_default: float | None = None,
                   progress: Callable[[StartRecord], Any] | None = None) -> list[StartRecord]:
    """Every start of a fit, in order (deterministic for a given seed); ``progress`` (optional) is
    called with each start's record as it finishes.

    Without ``base`` (a solved fit of the same structure), start 0 is the template gait of
    :mod:`slipfit.fits.fitting.startgait` continued to the subject's data (if that fails: the given start
    values from a forward-simulation guess, with the ocp layer's homotopy); the remaining starts are the
    given start values and then the quasi-random ones, each solved from the best trajectory so far
    with its own parameter values.  With ``base``, start 0 is ``base``'s own solution (its
    trajectory and its parameter values), then the start values and the quasi-random ones."""
    records: list[StartRecord] = []
    best = base
    best_obj = math.inf
    rows = sample_starts(free, n_starts, seed, method)
    if base is None:
        t0 = time.perf_counter()
        apex_free = any(f.name == "apex_speed" for f in free)
        log = SolveLog()
        res, tp, va, report = first_start(problem, objective, base_params,
                                          [f.name for f in free], gait_default, apex_free, log=log)
        start = {f.label: (va if f.name == "apex_speed" else float(tp.get(f.name, f.leg or tp.legs[0])))
                 for f in free}
        if res is not None:
            rec = _solved_record(objective, free, res, 0, start, t0, res.iterations, log)
            rec.reason = f"{report}; {rec.reason}"
            best, best_obj = rec.result, rec.objective
            rows = rows[:max(n_starts - 1, 0)]  # the given start values are start 1
        else:  # the given start values from a forward-simulation guess (with the ocp homotopy)
            rec = solve_start(problem, objective, free, rows[0], base_params, index=0,
                              gait_default=gait_default, log=log)
            rec.reason = f"template gait + target continuation: {report}; then the given start values: {rec.reason}"
            rec.wall_s = time.perf_counter() - t0
            if rec.status == Status.SOLVED:
                best, best_obj = rec.result, rec.objective
            rows = rows[1:]  # the given start values were start 0: not again
        records.append(rec)
        if progress is not None:
            progress(rec)
    else:  # a warm fit: its first start is the base's own solution (trajectory AND parameters)
        at = free_values(base, free)
        rows = [[at[f.label] for f in free]] + list(rows[:max(n_starts - 1, 0)])
    seed_of = _exploration_base(problem, best)
    # the given start values after a solved template start: their own trajectory first
    own_first = base is None and bool(records) and records[0].status == Status.SOLVED
    for j, row in enumerate(rows):
        i = len(records)
        rec = None
        if own_first and j == 0:
            t0, log = time.perf_counter(), SolveLog()
            rec = solve_start(problem, objective, free, row, base_params, index=i,
                              gait_default=gait_default, log=log, scan_ipopt=OWN_START_IPOPT)
            if rec.status != Status.SOLVED:
                own = rec
                rec = solve_start(problem, objective, free, row, base_params, base=seed_of,
                                  fallback=fallback, index=i, gait_default=gait_default,
                                  best_objective=best_obj, log=log)
                rec.reason = f"{own.reason}; then {rec.reason}"
                rec.iterations += own.iterations
                rec.wall_s = time.perf_counter() - t0
        if rec is None:
            rec = solve_start(problem, objective, free, row, base_params, base=seed_of, fallback=fallback,
                              index=i, gait_default=gait_default, best_objective=best_obj)
        records.append(rec)
        if progress is not None:
            progress(rec)
        if rec.status == Status.SOLVED and rec.objective < best_obj:
            best, best_obj = rec.result, rec.objective
            seed_of = _exploration_base(problem, best)
    polish_best(problem, objective, free, base_params, records, gait_default)
    return records


#: A polished best replaces the start's solution when its objective is lower by this factor.
POLISH_GAIN = 1.0 - 1e-6


def polish_best(problem, objective, free: Sequence[FreeVar], base_params: Params,
                records: list[StartRecord], gait_default: float | None = None) -> None:
    """Re-solve the best solved start from its own trajectory and parameter values with fresh
    IPOPT multipliers; keep the result (in that start's record, which says so) when it is
    verified and its objective lower.

    A start that ends a continuation can stop with IPOPT's success at a point that is not
    stationary for the fit's objective (the barrier and multipliers carried over from the
    continuation's last step satisfy the convergence test): measured on an independent walker's
    asymmetric omega2 subject, start 0 stopped at objective 2.4e-4, k.MP 1.0 % off; a fresh
    solve from that very point reached 2e-13 and the truth to 1e-8 in 20 iterations."""
    solved = [r for r in records if r.status == Status.SOLVED and r.result is not None]
    if not solved:
        return
    best = min(solved, key=lambda r: r.objective)
    at = free_values(best.result, free)
    t0 = time.perf_counter()
    rec = solve_start(problem, objective, free, [at[f.label] for f in free], base_params,
                      base=_exploration_base(problem, best.result), index=best.index,
                      gait_default=gait_default, best_objective=best.objective)
    # the polish's solves belong to the best start's record whether or not they are kept
    best.solves = list(best.solves) + list(rec.solves)
    best.wall_s += time.perf_counter() - t0
    best.iterations += rec.iterations
    if rec.status != Status.SOLVED or rec.objective >= POLISH_GAIN * best.objective:
        return
    best.reason = (f"{best.reason}; polished from its own solution (fresh multipliers): objective "
                   f"{best.objective:.4g} -> {rec.objective:.4g}; {rec.reason}")
    best.objective, best.values, best.result = rec.objective, rec.values, rec.result


def _exploration_base(problem, best):
    """What seeded starts start from: ``best`` itself on the problem's own mesh; a best that
    needed a refined mesh is interpolated back onto the problem's mesh (an exploration costs
    2-4x less per iteration there; a promising start is refined by :func:`solve_start`)."""
    if best is None or best.gait is None or not best.gait.ok:
        return best
    point = problem.warm_point(best.gait, best.params)
    return best if list(point.mesh) == list(best.mesh) else point
