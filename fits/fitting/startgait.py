"""Where a fit's first trajectory comes from: a template gait and a target continuation.

A subject's measured values (touchdown angles, speed) often admit no walking gait of the model at
all (the stroke table's steps exceed the fixed-pivot reach, see the data README), so a forward
simulation from them has nothing to offer IPOPT.  Instead:

1. **Template gait**: a periodic gait with the subject's laws and fixed parameters and easy
   values of the free ones (:data:`TEMPLATE_VALUES`; k~ 20, theta_td 20 deg, a gently moving COP),
   solved once per structure and process by :class:`slipfit.ocp.solve.GaitProblem` (with its
   homotopy fallback) and cached.
2. **Target continuation**: the fit NLP is solved with the data replaced by a blend of the
   template's own outputs and curves (s = 0: the template is the optimum) and the subject's
   (s = 1), s marched from 0 to 1 with warm starts, halving the step on failure.  Targets blend
   geometrically (they are positive), curve coefficients and stance times linearly.  Every step
   is a solve of the same built NLP with new NLP parameter values, capped
   (:data:`~slipfit.fits.fitting.options.CONTINUATION_JUMP_IPOPT`,
   :data:`~slipfit.fits.fitting.options.CONTINUATION_STEP_IPOPT`: an unconverged step is
   halved rather than ground out; one that IPOPT did not converge is first tried once more with
   the monotone barrier update, :data:`~slipfit.fits.fitting.options.CONTINUATION_RETRY_IPOPT`)
   and accepted when its re-simulation walks the same gait
   (:meth:`slipfit.ocp.solve.GaitProblem.converged`: within 100x the verification tolerances,
   a mesh's discretisation error).  A step whose optimum the mesh cannot represent (the
   re-simulation falls or is far off) is tried again on a mesh twice as fine.  The result at
   s = 1 must pass the verification, on a mesh twice as fine if it missed on its own.
3. If that fails, the **careful continuation**: every step verified to the tolerances (refining
   the mesh inside the step), uncapped, with the ocp layer's IPOPT settings
   (:data:`~slipfit.fits.fitting.options.CAREFUL_IPOPT`); first its jump from each template (at
   the template speed and at the subject's), then the fast path from the subject's template,
   then the careful steps (:func:`continuation_plan`).  Slower; the fast path finds a solved
   start for 13 of the 15 stroke subjects, a careful jump for the other two; the careful steps
   are what some noise-free synthetic subjects need (a coarse-mesh optimum that is not the
   physical gait).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from slipfit.models.laws import template_values
from slipfit.models.params import ModelConfig, Params
from slipfit.models.status import Status
from slipfit.ocp.solve import GaitProblem, GaitResult

from .objective import TARGETS, FitKey, FitObjective, curve_coefficients
from .options import (CAREFUL_IPOPT, CONTINUATION_JUMP_IPOPT, CONTINUATION_RETRY_IPOPT,
                      CONTINUATION_STEP_IPOPT, FIT_USE_ATLAS, TEMPLATE_SOLVE_OPTIONS, SolveLog)

#: Free parameters' values of the template gait (non-dimensional), from the law records
#: (:func:`slipfit.models.laws.template_values`) of the laws registered at import.
TEMPLATE_VALUES: dict[str, float] = template_values()
TEMPLATE_APEX_SPEED = 0.35

#: Continuation budget: solves per continuation, and the smallest step in s before it stalls.
CONTINUATION_MAX_SOLVES = 20
CONTINUATION_MIN_STEP = 1 / 32
#: The fast continuation gives up after this many failed steps in a row (the careful jump is
#: next, :func:`continuation_plan`).  A failed fast step costs its IPOPT caps and a retry on a
#: finer mesh, 1-6 s at the stroke fits' size.  Measured on the stroke cohort (omega2, start 0):
#: the 13 subjects the fast path solves never failed twice in a row (stroke_01: 3 single
#: failures in 12 solves); stroke_04 and stroke_09, which a careful jump solves, failed 5 and 3
#: times in a row at the end of 8 and 12 steps (20 s and 30 s).
FAST_MAX_FAILS_IN_A_ROW = 2

_TEMPLATES: dict[tuple, GaitResult | None] = {}


def _key(config: ModelConfig, params: Params, va: float) -> tuple:
    vals = tuple(sorted((n, tuple(sorted(d.items()))) for n, d in params.values.items()))
    data = tuple(sorted((n, tuple(sorted(d.items()))) for n, d in params.data_constants.items()))
    return (config, vals, data, round(va, 12))


def template_params(base: Params, names: Sequence[str], config: ModelConfig | None = None) -> Params:
    """``base`` with every parameter in ``names`` set to its template value (the records of
    ``config``'s laws; of every registered law when ``config`` is None)."""
    values = template_values(config)
    upd = {n: {leg: values[n] for leg in base.legs} for n in set(names) if n in values}
    return base.replace(upd)


def continued_fixed(problem: GaitProblem, template: Params) -> dict[tuple[str, str], tuple[float, float]]:
    """The FIXED parameters whose template value differs from the fit's: ``{(name, leg):
    (template value, the fit's value)}``, continued along with the data (a measured 3 deg
    touchdown angle is reached from the template's 20 deg, not started at)."""
    free = set(problem.free)
    target = problem.case.params
    out = {}
    for name in problem.case.config.used_params:
        for leg in target.legs:
            if (name, leg) in free or (problem.case.config.symmetric and (name, target.legs[0]) in free):
                continue
            a, b = float(template.get(name, leg)), float(target.get(name, leg))
            if a != b:
                out[(name, leg)] = (a, b)
    return out


def blend_params(params: Params, fixed: dict[tuple[str, str], tuple[float, float]], s: float) -> Params:
    """``params`` with the continued fixed parameters at ``s`` (0: template, 1: the fit's)."""
    if not fixed:
        return params
    upd: dict[str, dict[str, float]] = {}
    for (name, leg), (a, b) in fixed.items():
        upd.setdefault(name, {})[leg] = b if s >= 1.0 else (1 - s) * a + s * b
    return params.replace(upd)


def template_gait(config: ModelConfig, params: Params, apex_speed: float) -> GaitResult | None:
    """The solved, verified periodic gait of ``config`` at ``params`` and ``apex_speed`` (cached
    per process), or None when even the homotopy fails."""
    key = _key(config, params, apex_speed)
    if key not in _TEMPLATES:
        case = {"model": config.to_dict(), "params": params.to_dict(), "apex_speed": apex_speed}
        res = GaitProblem(case, options=TEMPLATE_SOLVE_OPTIONS).solve(use_atlas=FIT_USE_ATLAS)
        _TEMPLATES[key] = res if res.solved else None
        if len(_TEMPLATES) > 32:
            _TEMPLATES.pop(next(iter(_TEMPLATES)))
    return _TEMPLATES[key]


def gait_hook_values(objective: FitObjective, gait) -> dict[str, Any]:
    """The objective's hook values with the DATA replaced by ``gait``'s own outputs and curves
    (the template is then an optimum of the fit NLP)."""
    hv = objective.hook_values()
    out = gait.outputs()
    if objective.target_keys:
        vals = []
        for (name, leg), data in zip(objective.target_keys, objective.target_values):
            v = out.get(name)
            v = v.get(leg) if isinstance(v, dict) else v
            vals.append(float(v) if v is not None and v * data > 0 else float(data))
        hv[TARGETS] = np.array(vals)
    cache = {}
    for leg, kf in objective.curves:
        if leg not in cache:
            cache[leg] = gait.grf(leg)
        df = cache[leg]
        t = df["t"].to_numpy()
        col = {"grf:fy": "fy", "grf:fx": "fx", "power:p": "power", "power:p_vertical": "power_y"}[kf]
        hv[FitKey("coef", leg, kf)] = curve_coefficients(t / t[-1], df[col].to_numpy(), objective.n_sine)
    for leg in objective.stance_legs:
        hv[FitKey("stance", leg)] = [float(out["stance_time"][leg]), objective.stance_weights[leg]]
    if objective.plausibility is not None:  # bounds (and the speed equality) the gait meets
        hv.update(objective.plausibility.relaxed_values(gait, gait.params))
    return hv


def blend_hook_values(h0: dict[str, Any], h1: dict[str, Any], s: float) -> dict[str, Any]:
    """Hook values at continuation parameter ``s`` (0: ``h0``, 1: ``h1``)."""
    out = {}
    for k, v1 in h1.items():
        a, b = np.asarray(h0[k], float), np.asarray(v1, float)
        term = FitKey.parse(k).term if str(k).startswith("fit:") else None
        if term == TARGETS.term:
            out[k] = np.where(a * b > 0, np.sign(b) * np.abs(a) ** (1 - s) * np.abs(b) ** s,
                              (1 - s) * a + s * b)
        elif term == "stance":
            out[k] = [(1 - s) * a[0] + s * b[0], b[1]]
        else:
            out[k] = (1 - s) * a + s * b
    return out


def continuation_solve(problem: GaitProblem, objective: FitObjective, template: GaitResult, *,
                       careful: bool = False, log: SolveLog | None = None,
                       first_step: float = 1.0, jump_only: bool = False
                       ) -> tuple[GaitResult | None, str]:
    """Solve the fit NLP from ``template`` by target continuation (see the module docstring).

    Starts at the template's parameters and apex speed (fixed parameters continued from their
    template values to the fit's: :func:`continued_fixed`); at most
    :data:`CONTINUATION_MAX_SOLVES` solves, steps down to :data:`CONTINUATION_MIN_STEP` (the fast
    one: at most :data:`FAST_MAX_FAILS_IN_A_ROW` failed steps in a row).  Returns
    the solved result at s = 1 (or None) and a one-line report.  ``careful``: every step uncapped, with
    :data:`CAREFUL_IPOPT`, verified to the tolerances and refined where it misses them (slower;
    the fallback when the fast path fails).  ``log`` records every solve with its IPOPT options.
    ``first_step``: the first step's size in s (1: the jump to the data); ``jump_only``: stop
    after that first step if it fails (no halving)."""
    log = log if log is not None else SolveLog()
    params, gait_value = template.params, float(template.apex.vx)
    fixed = continued_fixed(problem, params)
    name = "careful target continuation" if careful else "target continuation"
    step_solve = _careful_step if careful else _fast_step
    h1 = objective.hook_values()
    h0 = gait_hook_values(objective, template.gait)
    cur = log.solve(problem, "template gait as the fit's start", params, gait_value,
                    guess_gait=template.gait, hook_values=h0, homotopy=False,
                    ipopt=CAREFUL_IPOPT if careful else None)
    if not cur.solved:
        return None, f"template gait as the fit's start: {cur.status}: {cur.message}"
    s, step, n, fails = 0.0, float(first_step), 1, 0
    while s < 1.0 and n < CONTINUATION_MAX_SOLVES:
        nxt = min(1.0, s + step)
        res, accepted, used = step_solve(problem, cur, blend_params(cur.params, fixed, nxt),
                                         next_gait_value(problem, cur, gait_value),
                                         blend_hook_values(h0, h1, nxt), first=n == 1, log=log)
        n += used
        if accepted:
            s, cur, fails = nxt, res, 0
            step = min(2 * step, 1.0)
        else:
            fails += 1
            if jump_only:
                return None, f"{name}: the jump to the data failed: {res.status}: {res.message}"
            if not careful and fails >= FAST_MAX_FAILS_IN_A_ROW:
                return None, (f"{name}: {fails} failed steps in a row at s = {s:.3g}: "
                              f"{res.status}: {res.message}")
            step = (nxt - s) / 2  # of the step tried (it may have been clipped at s = 1)
            if step < CONTINUATION_MIN_STEP:
                return None, (f"{name} stalled at s = {s:.3g} (step {2 * step:.3g}): "
                              f"{res.status}: {res.message}")
    if s < 1.0:
        return None, f"{name}: {n} solves reached s = {s:.3g} only"
    if not cur.solved:  # converged on the mesh but not verified: on a finer one from its gait
        res = log.refined(problem, "continuation result on a finer mesh", cur,
                          next_gait_value(problem, cur, gait_value), hook_values=h1)
        n += 1
        if not res.solved:
            return None, f"{name} reached s = 1; verification: {res.status}: {res.message}"
        cur = res
    cont = f", continuing {', '.join(f'{n_}.{l}' for n_, l in fixed)}" if fixed else ""
    return cur, f"template gait + {name}{cont} ({n} solves)"


def next_gait_value(problem: GaitProblem, cur: GaitResult, gait_value: float) -> float:
    """The gait value of the next solve from ``cur``: its apex speed when that is free, else
    ``gait_value``."""
    free = problem.gait_free or "apex_speed" in problem.case.free
    return float(cur.apex.vx) if free else gait_value


def _fast_step(problem: GaitProblem, cur: GaitResult, params: Params, va: float, hv: dict[str, Any], *,
               first: bool, log: SolveLog) -> tuple[GaitResult, bool, int]:
    """One capped step on ``cur``'s mesh: ``(result, accepted, solves used)``."""
    # primal warm start only: stale duals of the previous targets cost more (measured)
    caps = CONTINUATION_JUMP_IPOPT if first else CONTINUATION_STEP_IPOPT
    label = "continuation jump" if first else "continuation step"
    res = log.solve(problem, label, params, va, warm=cur, warm_duals=False, hook_values=hv,
                    refinements=0, ipopt=caps)
    ok = problem.converged(res)
    used = 1
    if not ok and res.status in (Status.NOT_CONVERGED, Status.INFEASIBLE):
        # IPOPT did not converge: once more with the monotone barrier update (see
        # CONTINUATION_RETRY_IPOPT), then the step is judged on that solve
        res = log.solve(problem, f"{label} with the monotone barrier update", params, va, warm=cur,
                        warm_duals=False, hook_values=hv, refinements=0,
                        ipopt={**caps, **CONTINUATION_RETRY_IPOPT})
        ok, used = problem.converged(res), 2
    if ok or res.status != Status.FAILED_VERIFICATION:
        return res, ok, used
    # IPOPT converged to a gait this mesh cannot represent: the step again on a mesh twice as
    # fine, from the failed step's re-simulated gait (the physical gait near the optimum) or, if
    # that fell, from the last accepted step; capped as a step
    src = res if res.gait is not None and res.gait.ok else replace(cur, params=params)
    res = log.refined(problem, "continuation step on a finer mesh", src, va, hook_values=hv,
                      ipopt=CONTINUATION_STEP_IPOPT)
    return res, problem.converged(res), used + 1


def _careful_step(problem: GaitProblem, cur: GaitResult, params: Params, va: float, hv: dict[str, Any], *,
                  first: bool, log: SolveLog) -> tuple[GaitResult, bool, int]:
    """One uncapped step, verified (mesh refined inside the solve if needed)."""
    res = log.solve(problem, "careful continuation step", params, va, warm=cur,
                    warm_duals=False, hook_values=hv, ipopt=CAREFUL_IPOPT)
    return res, res.solved, 1


def continuation_plan(speeds: Sequence[float]) -> list[tuple[str, float]]:
    """The order of a fit's template continuations over the template apex ``speeds``:
    ``("fast", va)``, ``("careful jump", va)`` (one careful solve from the template to the data)
    or ``("careful steps", va)`` (the careful continuation after its failed jump: steps from
    s = 0.5).  The fast path from the first template; where it fails, the careful jump from each
    template before anything is ground out; then the fast path from the other templates; then
    the careful steps.  Measured on the stroke cohort: the fast path from the first template
    solves 13 of 15; stroke_04 and stroke_09 were solved by a careful jump (from the first and
    the second template) after 2 and 3 failed continuations of 10-15 solves each (50 s and 73 s
    of their 52 s and 88 s)."""
    first, rest = list(speeds[:1]), list(speeds[1:])
    return ([("fast", va) for va in first] + [("careful jump", va) for va in speeds]
            + [("fast", va) for va in rest] + [("careful steps", va) for va in speeds])


def first_start(problem: GaitProblem, objective: FitObjective, base: Params,
                free_names: Sequence[str], gait_default: float, apex_free: bool,
                log: SolveLog | None = None) -> tuple[GaitResult | None, Params, float, str]:
    """The fit's first solved trajectory: template gait, then target continuation.

    Returns ``(result or None, template params, template apex speed, report)``; ``log`` records
    every solve of the fit NLP with its IPOPT options."""
    config = problem.case.config
    # every parameter at its template value: the free ones start there, the fixed ones are
    # continued from there to the fit's values (continued_fixed)
    tp = template_params(base, config.used_params, config)
    reports = []
    speeds = [va for va in ([TEMPLATE_APEX_SPEED, gait_default] if apex_free else [gait_default])
              if va > 0 and math.isfinite(va)]
    if len(speeds) == 2 and abs(speeds[0] - speeds[1]) < 1e-12:
        speeds = speeds[:1]
    for kind, va in continuation_plan(speeds):
        tmpl = template_gait(config, tp, va)
        if tmpl is None:
            if kind == "fast":
                reports.append(f"no template gait at apex speed {va:.3g}")
            continue
        res, rep = continuation_solve(problem, objective, tmpl, careful=kind != "fast", log=log,
                                      jump_only=kind == "careful jump",
                                      first_step=0.5 if kind == "careful steps" else 1.0)
        if res is not None:
            return res, tp, va, rep
        reports.append(rep)
    return None, tp, gait_default, "; ".join(reports)
