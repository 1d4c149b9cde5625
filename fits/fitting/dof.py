"""Honest degrees of freedom of a fit (SPEC section 9 ``dof``; issue 12).

A fit has free quantities (model parameters per leg, the apex speed), some of which the periodic
gait itself fixes: with a moving COP in an asymmetric gait (or a law that is not reversible) the
vx periodicity is an independent condition (SPEC sec. 3), so the apex speed is not free to fit
anything.  Its data are the targets and curves of the objective; but targets computed from other
targets carry no information of their own: the walking speed is stride length / stride time, i.e.
a function of the step lengths and the four support times when those are targets too; a cadence
is 60 / (single + double support); a stance time the sum of three support phases.

The number of independent data is therefore the RANK of the map from the stride's events to the
targets: every target with an event formula in the output registry
(:data:`slipfit.models.outputs.OUTPUTS`) is differentiated with respect to the event quantities
of one stride (times and positions of the touchdowns and lift-offs, touchdown and lift-off angles,
apex speed, energy; a symmetric gait's second step the mirror of its first), at generic event
values; targets between events (peak force, COM excursion) count one each.  The stance times of
the curve terms are added as stance-time data; each curve adds its basis coefficients (a curve
is many data: its shape).

``dof`` = {"free", "fixed_by_periodicity", "n_effective_unknowns", "n_data", "n_target_data",
"n_curve_data", "targets_dependent", "overdetermined", "warning"}.
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any, Sequence

import numpy as np

from slipfit.models.outputs import OUTPUTS, StrideEvents
from slipfit.models.params import ModelConfig

#: Relative singular-value threshold of the rank of the target map.
RANK_TOL = 1e-7

#: Generic event values of one stride (non-dimensional; asymmetric, every quantity distinct):
#: i = "A" at the first apex, j = "B".
_GENERIC = dict(T=2.31, t_td_j=0.52, t_lo_i=0.77, t_td_i=1.71, t_lo_j=1.93, p_td_i0=-0.17,
                p_td_j=0.41, p_lo_i=0.03, p_td_i=1.02, p_lo_j=0.58, theta_td_j=0.31,
                theta_td_i=0.27, theta_lo_i=0.36, theta_lo_j=0.33, apex_speed=0.41, energy=1.07)


def fixed_by_periodicity(config: ModelConfig, free: Sequence[str]) -> list[str]:
    """Free quantities the periodic gait fixes: the apex speed when vx periodicity is imposed
    (:meth:`slipfit.models.laws.CopLaw.vx_independent`) and the apex speed is free."""
    if "apex_speed" in free and config.cop_law.vx_independent(config.symmetric):
        return ["apex_speed"]
    return []


def _events(u: np.ndarray, symmetric: bool) -> StrideEvents:
    """StrideEvents from a primitive vector: the 16 fields (asymmetric), or the first step's
    (symmetric: the second step repeats it, shifted by a step length and a step time)."""
    names = list(_GENERIC)
    if not symmetric:
        return StrideEvents("A", "B", **dict(zip(names, u)))
    Ts, t_td_j, t_lo_i, p0, sl, d, th, th_lo, va, E = u
    return StrideEvents("A", "B", T=2 * Ts, t_td_j=t_td_j, t_lo_i=t_lo_i, t_td_i=t_td_j + Ts,
                        t_lo_j=t_lo_i + Ts, p_td_i0=p0, p_td_j=p0 + sl, p_lo_i=p0 + d,
                        p_td_i=p0 + 2 * sl, p_lo_j=p0 + sl + d, theta_td_j=th, theta_td_i=th,
                        theta_lo_i=th_lo, theta_lo_j=th_lo, apex_speed=va, energy=E)


def _generic(symmetric: bool) -> np.ndarray:
    if not symmetric:
        return np.array(list(_GENERIC.values()), float)
    g = _GENERIC
    return np.array([g["T"] / 2, g["t_td_j"], g["t_lo_i"], g["p_td_i0"], 0.58, 0.2,
                     g["theta_td_j"], g["theta_lo_i"], g["apex_speed"], g["energy"]], float)


def _value(name: str, leg: str | None, ev: StrideEvents, legs: Sequence[str]) -> float:
    v = OUTPUTS[name].formula(ev)
    if isinstance(v, dict):
        return float(v[{legs[0]: "A", legs[1]: "B"}[leg]])
    return float(v)


def target_rank(keys: Sequence[tuple[str, str | None]], legs: Sequence[str], symmetric: bool
                ) -> tuple[int, list[str]]:
    """Rank of the targets ``keys`` ((output, leg) pairs) as functions of one stride's events,
    and the keys that add nothing to those before them (in order)."""
    rows_keys, extra = [], 0
    for name, leg in keys:
        spec = OUTPUTS.get(name if name != "cadence" else "step_frequency")
        if spec is None:
            continue
        if spec.formula is None:
            extra += 1            # between events (peak force, excursion): one datum each
            continue
        rows_keys.append((spec.name, leg, f"{name}.{leg}" if leg else name))
    u0 = _generic(symmetric)
    rows = []
    for name, leg, _ in rows_keys:
        f0 = _value(name, leg, _events(u0, symmetric), legs)
        row = np.empty(u0.size)
        for k in range(u0.size):
            h = 1e-6 * max(1.0, abs(u0[k]))
            up, dn = u0.copy(), u0.copy()
            up[k] += h
            dn[k] -= h
            row[k] = (_value(name, leg, _events(up, symmetric), legs)
                      - _value(name, leg, _events(dn, symmetric), legs)) / (2 * h)
        rows.append(row / max(abs(f0), 1e-12))
    dependent, rank = [], 0
    for n in range(1, len(rows) + 1):
        s = np.linalg.svd(np.array(rows[:n]), compute_uv=False)
        r = int(np.sum(s > RANK_TOL * s[0])) if s.size and s[0] > 0 else 0
        if r == rank:
            dependent.append(rows_keys[n - 1][2])
        rank = r
    return rank + extra, dependent


def degrees_of_freedom(config: ModelConfig, free_labels: Sequence[str], free_items: Sequence[str],
                       objective) -> dict[str, Any]:
    """The ``dof`` record of a fit (see the module docstring).

    ``free_labels``: the fit's free quantities as labels (``k.MP``, ``apex_speed``);
    ``free_items``: the fit configuration's ``free`` list; ``objective``: its FitObjective."""
    legs = list(config.legs)
    keys = [(n, l) for (n, l), w in zip(objective.target_keys, objective.target_weights) if w > 0]
    st_keys = [("stance_time", leg) for leg in objective.stance_legs
               if objective.stance_weights.get(leg, 0) > 0 and ("stance_time", leg) not in keys]
    n_targets, dependent = target_rank(keys + st_keys, legs, config.symmetric)
    curves = [c for c in objective.curves if objective.curve_weights.get(c, 0) > 0]
    n_curve = len(curves) * (objective.n_sine + 2)
    periodic = fixed_by_periodicity(config, free_items)
    n_unknown = len(free_labels) - len(periodic)
    n_data = n_targets + n_curve
    out = {"free": list(free_labels), "fixed_by_periodicity": periodic,
           "n_effective_unknowns": n_unknown, "n_data": n_data, "n_target_data": n_targets,
           "n_curve_data": n_curve, "targets_dependent": dependent,
           "overdetermined": bool(n_data > n_unknown), "warning": None}
    if not out["overdetermined"]:
        out["warning"] = (f"not over-determined: {n_data} independent data for {n_unknown} "
                          f"effective unknowns ({len(free_labels)} free"
                          + (f", {', '.join(periodic)} fixed by periodicity" if periodic else "")
                          + "): the fit interpolates, it does not estimate; add data (measured "
                          "touchdown angles, walking speed, curves) or fix parameters")
    return out
