"""Profile intervals of a fit's free quantities (issue #14): re-solve with one quantity fixed.

For a free quantity j the profile P_j(t) is the fit's objective (without its scale) minimised
over the other free quantities with j held at t.  In the linearised problem
P_j(t) - P_min = (t - t_hat)^2 / (H^-1)_jj with H = E^T E (:mod:`.uncertainty`), so the interval
of half-width q sqrt(V_jj) of the sandwich covariance V is where the profile rises by

    Delta_j = q^2 V_jj / (H^-1)_jj

(the likelihood-ratio interval when the weights are 1 / variance; the sandwich-calibrated one
otherwise).  The profile interval is where the RE-SOLVED fits' objective rises by Delta_j: on a
nonlinear model it is asymmetric where the Gauss-Newton one is not, and it needs no
linearisation of the gait.  Each end is found from the Gauss-Newton end by the quadratic update
t <- t_hat + (t - t_hat) sqrt(Delta_j / (P_j(t) - P_min)), until the rise is within
:data:`PROFILE_RTOL` of Delta_j (each evaluation one fit of :data:`PROFILE_STARTS` starts).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np

from slipfit.models.params import PARAM_SPECS

#: Relative tolerance of an end's objective rise against Delta_j, and the evaluations per end.
PROFILE_RTOL = 0.1
PROFILE_MAX_EVALS = 4
#: Starts of each refit: the template gait continued to the data, and the fitted values (the
#: estimate next to the end) from their own forward-simulation guess (:mod:`.multistart`).  The
#: template path alone can end on another branch of gaits: at the lower apex-speed end of a VBLA
#: fit (k~ 21.9, rho 0.30) it ended at k~ 16.3, rho 0.37 with objective 0.33 instead of 2.7e-3,
#: and the end search then shrank the interval to a hundredth of its width.
PROFILE_STARTS = 2


def _fixed_fit_options(res, label: str, value: float) -> dict[str, Any]:
    """Options of a refit of ``res`` with ``label`` held at ``value`` and the other free
    quantities starting at their fitted values."""
    cfg = res.config
    params = res.params.to_dict()
    name, _, leg = label.partition(".")
    free = []
    for item in cfg.free:
        iname, _, ileg = item.partition(".")
        if item == label:
            continue
        if iname == name and not ileg and leg:  # "k" frees both legs: keep the other one
            free += [f"{name}.{lg}" for lg in res.params.legs if lg != leg]
            continue
        free.append(item)
    opts: dict[str, Any] = {
        "model": cfg.model, "weights": dict(cfg.weights), "targets": cfg.targets,
        "solve_options": cfg.solve_options, "walking_speed": cfg.walking_speed,
        "plausibility": cfg.plausibility.to_dict(), "stability": "off",
        "identifiability": False, "uncertainty": False, "starts": PROFILE_STARTS, "seed": cfg.seed}
    if name == "apex_speed":
        opts["apex_speed"] = value
    else:
        cur = params.get(name)
        if leg:
            cur = dict(cur) if isinstance(cur, dict) else {lg: cur for lg in res.params.legs}
            cur[leg] = value
        else:
            cur = value
        params[name] = cur
        if "apex_speed" in cfg.free:
            opts["apex_speed"] = float(res.best.apex.vx)
            free.append("apex_speed")
    opts["params"] = params
    opts["free"] = free
    return opts


def profile_intervals(res, labels: Sequence[str] | None = None,
                      fit_fn: Callable[..., Any] | None = None) -> dict[str, Any]:
    """Profile intervals of the solved fit ``res`` (a FitResult with an available Gauss-Newton
    ``uncertainty`` record) for ``labels`` (default: every free quantity with a GN interval).

    Returns ``{"method", "level", "params": {label: {"value", "lower", "upper", "rise_lower",
    "rise_upper", "target_rise", "evaluations", "note"}}}``; an end that could not be found
    (a refit failed) is None with the reason in ``note``."""
    from .fit import fit as _fit

    fit_fn = fit_fn or _fit
    u = res.uncertainty or {}
    if not res.solved or not u.get("available"):
        return {"method": "profile", "available": False,
                "reason": "needs a solved fit with Gauss-Newton intervals"
                          + (f" ({u.get('reason')})" if u.get("reason") else "")}
    gn = u["gn"]
    lab_all = u["labels"]
    V = np.asarray(u["covariance"], float)
    Hinv = np.asarray(gn["h_inverse"], float)
    q = float(u["quantile"])
    f_min = float(gn["objective"])
    out: dict[str, Any] = {}
    for lab in (labels or lab_all):
        if lab not in lab_all:
            raise ValueError(f"profile: {lab!r} is not a free quantity with an interval "
                             f"(free: {lab_all})")
        j = lab_all.index(lab)
        t_hat = float(u["params"][lab]["value"])
        delta = q * q * V[j, j] / Hinv[j, j] if Hinv[j, j] > 0 else math.nan
        rec: dict[str, Any] = {"value": t_hat, "target_rise": delta, "evaluations": 0, "note": []}
        name = lab.partition(".")[0]
        lo_b, hi_b = PARAM_SPECS[name].fit_bounds if name in PARAM_SPECS else (1e-3, 5.0)
        for side, key in ((-1, "lower"), (1, "upper")):
            t = float(u["params"][lab][key])
            end, rise = None, None
            for _ in range(PROFILE_MAX_EVALS):
                t = min(max(t, lo_b), hi_b)
                r = fit_fn(res.subject, **_fixed_fit_options(res, lab, t))
                rec["evaluations"] += 1
                if not r.solved:
                    rec["note"].append(f"{key}: refit at {lab} = {t:.4g} not solved ({r.status})")
                    break
                obj = min(s.objective for s in r.starts if s.objective is not None
                          and str(s.status) == "solved")
                rise = max(obj - f_min, 0.0)
                end = t
                if not math.isfinite(delta) or abs(rise - delta) <= PROFILE_RTOL * delta:
                    break
                if rise <= 0:
                    t = t_hat + 2 * (t - t_hat)
                else:
                    t = t_hat + (t - t_hat) * math.sqrt(delta / rise)
            rec[key], rec[f"rise_{key}"] = end, rise
        rec["note"] = "; ".join(rec["note"]) or None
        out[lab] = rec
    return {"method": "profile (re-solved fits, threshold q^2 V_jj / (H^-1)_jj)", "available": True,
            "level": u["level"], "params": out}
