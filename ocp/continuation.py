"""Continuation: families of periodic gaits over one quantity, and homotopy from easier gaits.

Each step re-solves the same built NLP from the previous solution (build once, solve many) and
is verified by re-simulation like every solve; the return-map eigenvalues of every member are
computed from the simulator (thesis sec. 3.3, Fig. 3.9 and 3.13 as data).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from slipfit.models.stability import return_map_eigenvalues

from .homotopy import easy_values, homotopy_solve, march
from .solve import GaitProblem, GaitResult

__all__ = ["family", "easy_values", "homotopy_solve", "march"]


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
