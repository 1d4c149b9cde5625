"""Homotopy: reach a hard gait from an easier one of the same laws (build once, solve many).

The easy parameter values of each law come from its record (``easy_values`` of
:mod:`slipfit.models.laws`: a COP that moves gently, or not at all).  Used by
:meth:`slipfit.ocp.solve.GaitProblem.solve` when a direct solve fails, and by the continuation
module.  ``problem`` is a :class:`~slipfit.ocp.solve.GaitProblem` (only its ``case``, ``solve``
and ``solve_once`` are used, so this module does not import the solver).
"""
from __future__ import annotations

from typing import Any

from slipfit.models.params import ModelConfig, Params


def easy_values(config: ModelConfig) -> dict[str, float]:
    """Parameter values from which ``config``'s gaits are easiest to reach (both laws' records)."""
    return {**dict(config.touchdown_law.easy_values), **dict(config.cop_law.easy_values)}


def blend(a: Params, b: Params, lam: float) -> Params:
    """Parameters on the straight line from ``a`` (lam = 0) to ``b`` (lam = 1); data kept."""
    vals = {n: {l: (1 - lam) * a.values[n][l] + lam * b.values[n][l] for l in a.legs} for n in a.values}
    return b.with_values(vals)


def march(problem, start, p0: Params, p1: Params, g0: float, g1: float,
          hook_values: dict[str, Any] | None = None, *, first_step: float = 0.25,
          min_step: float = 1 / 64, max_solves: int = 40):
    """Walk from the solved ``start`` at (p0, g0) to (p1, g1) along a straight line, halving the
    step on failure.  Returns the solved end point or None."""
    lam, step, cur, n = 0.0, first_step, start, 0
    while lam < 1.0 and n < max_solves:
        nxt = min(1.0, lam + step)
        res = problem.solve(blend(p0, p1, nxt), (1 - nxt) * g0 + nxt * g1, warm=cur,
                            hook_values=hook_values, warm_duals=False)
        n += 1
        if res.solved:
            lam, cur = nxt, res
            step = min(step * 1.5, 0.5)
        else:
            step /= 2
            if step < min_step:
                return None
    return cur if lam >= 1.0 else None


def homotopy_solve(problem, params: Params, gait_value: float,
                   hook_values: dict[str, Any] | None = None, use_atlas: bool = True):
    """Solve at an easier parameter set of the same laws, then continue to ``params``
    (``use_atlas``: the easier gait's cold start, see :meth:`GaitProblem.solve`)."""
    easy = easy_values(problem.case.config)
    upd = {n: {l: v for l in params.legs} for n, v in easy.items()
           if any(params.values[n][l] != v for l in params.legs)}
    if not upd:
        return None
    p0 = params.replace(upd)
    start = problem.solve_once(p0, gait_value, hook_values=hook_values, use_atlas=use_atlas)
    if not start.solved:
        return None
    res = march(problem, start, p0, params, gait_value, gait_value, hook_values)
    if res is not None:
        res.notes.append(f"homotopy from {upd} to the given values")
    return res
