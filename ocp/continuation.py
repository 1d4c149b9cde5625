"""Continuation: families of periodic gaits over one quantity, and homotopy from easier gaits.

Each step re-solves the same built NLP from the previous solution (build once, solve many) and
is verified by re-simulation like every solve; the return-map eigenvalues of every member are
computed from the simulator (thesis sec. 3.3, Fig. 3.9 and 3.13 as data).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from slipfit.models.params import Params
from slipfit.models.stability import return_map_eigenvalues

from .solve import GaitProblem, GaitResult

#: Parameter values from which each COP law's gaits are easiest to reach (a moving COP that
#: moves gently, or not at all).
EASY_VALUES: dict[str, dict[str, float]] = {
    "tan": {"n_gamma": 4.0},
    "omega2": {"mu": 0.0},
    "omega1": {"u_td": 0.0},
    "fixed": {},
}


def _blend(a: Params, b: Params, lam: float) -> Params:
    vals = {n: {l: (1 - lam) * a.values[n][l] + lam * b.values[n][l] for l in a.legs} for n in a.values}
    return Params(a.legs, vals)


def march(problem: GaitProblem, start: GaitResult, p0: Params, p1: Params, g0: float, g1: float,
          hook_values: dict[str, Any] | None = None, *, first_step: float = 0.25,
          min_step: float = 1 / 64, max_solves: int = 40) -> GaitResult | None:
    """Walk from the solved ``start`` at (p0, g0) to (p1, g1) along a straight line, halving the
    step on failure.  Returns the solved end point or None."""
    lam, step, cur, n = 0.0, first_step, start, 0
    while lam < 1.0 and n < max_solves:
        nxt = min(1.0, lam + step)
        res = problem.solve(_blend(p0, p1, nxt), (1 - nxt) * g0 + nxt * g1, warm=cur,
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


def homotopy_solve(problem: GaitProblem, params: Params, gait_value: float,
                   hook_values: dict[str, Any] | None = None) -> GaitResult | None:
    """Solve at an easier parameter set of the same laws, then continue to ``params``."""
    easy = EASY_VALUES.get(problem.case.config.cop, {})
    upd = {n: {l: v for l in params.legs} for n, v in easy.items()
           if any(params.values[n][l] != v for l in params.legs)}
    if not upd:
        return None
    p0 = params.replace(upd)
    start = problem._solve(p0, gait_value, hook_values=hook_values)
    if not start.solved:
        return None
    res = march(problem, start, p0, params, gait_value, gait_value, hook_values)
    if res is not None:
        res.notes.append(f"homotopy from {upd} to the given values")
    return res


def family(case: dict, quantity: str, values: Sequence[float], *, leg: str | None = None,
           eigenvalues: bool = True, **options: Any) -> list[dict[str, Any]]:
    """Periodic gaits along ``quantity`` ("apex_speed", "energy" or a parameter name such as
    "td_angle" or "k"; ``leg`` restricts a parameter to one leg) at ``values``, in order.

    Returns one dict per value: ``{quantity: value, "status", "apex", "outputs", "eigenvalues"}``
    (|eigenvalue| < 1: stable); members that fail keep their status and message.
    """
    problem = GaitProblem(case, options=options)
    gq = problem.case.gait_quantity
    out: list[dict[str, Any]] = []
    prev: GaitResult | None = None
    base = problem.case.params
    for v in values:
        v = float(v)
        if quantity in ("apex_speed", "energy"):
            if quantity != gq:
                raise ValueError(f"quantity {quantity!r} differs from the case's {gq!r}")
            params, gv = base, v
        else:
            legs = [leg] if leg else list(base.legs)
            params, gv = base.replace({quantity: {l: v for l in legs}}), problem.case.gait_value
        if prev is not None and prev.solved:
            res = problem.solve(params, gv, warm=prev, warm_duals=False)
            if not res.solved:
                res = problem.solve(params, gv)
        else:
            res = problem.solve(params, gv)
        row: dict[str, Any] = {quantity: v, "status": res.status, "message": res.message}
        if res.solved:
            d = res.to_dict()
            row.update(apex=d["apex"], outputs=d["outputs"], params=d["params"])
            if eigenvalues:
                eig = return_map_eigenvalues(res.case.config, res.params, res.apex)
                row["eigenvalues"] = [complex(e) for e in np.atleast_1d(eig)]
                row["stable"] = bool(np.max(np.abs(eig)) < 1)
            prev = res
        out.append(row)
    return out
