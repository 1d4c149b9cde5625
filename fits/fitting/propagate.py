"""Intervals of a predicted gait propagated from the fit's parameter covariance (delta method).

The fit's ``uncertainty`` record (:mod:`slipfit.fits.fitting.uncertainty` on the lead's side)
carries ``{"level", "labels": ["k.MP", "td_angle.LP", ...], "covariance": [[...]]}`` in the fit's
non-dimensional parameter units (those of ``FIT["params"]``), optionally ``"quantile"`` (the
normal or Student-t quantile of the level) and ``"available"``.  For a prediction at walking
speed V:

    g_j = d y / d theta_j     (central differences of re-solved predictions at V, each
                               warm-started from the prediction; theta_j +- h_j)
    SD(y) = sqrt(g^T C g),    interval = y +- q SD,

for every SI output y of ``outputs_si``; q is the record's ``quantile``, else the normal quantile
of its level (``scipy.stats.norm.ppf((1 + level) / 2)``).  Labels that a prediction does not keep
(the apex speed: the speed decides it) are left out, i.e. C is marginalised to the kept
parameters; a label whose parameter the speed also decides (a touchdown angle) is perturbed as
the fitted value its soft target holds.  ``RESULT["intervals_si"] = {output: {leg: [lo, hi]}}``
(or ``[lo, hi]`` per gait) and ``RESULT["intervals"]`` = the method, level, quantile, labels
used and left out, steps and the SDs.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
from scipy.stats import norm

from slipfit.models.params import PARAM_NAMES

#: Relative finite-difference step h_j = FD_STEP * max(|theta_j|, FD_FLOOR).
FD_STEP = 1e-3
FD_FLOOR = 0.05


def _flat(outputs: Mapping[str, Any]) -> dict[tuple[str, str | None], float]:
    out = {}
    for name, v in outputs.items():
        if isinstance(v, Mapping):
            for leg, x in v.items():
                if isinstance(x, (int, float)) and math.isfinite(x):
                    out[(name, leg)] = float(x)
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out[(name, None)] = float(v)
    return out


def _unavailable(reason: str) -> dict[str, Any]:
    return {"intervals_si": None, "intervals": {"available": False, "reason": reason}}


def covariance_of(record: Mapping[str, Any]) -> tuple[list[str], np.ndarray, float, float]:
    """``(labels, C, level, quantile)`` of an uncertainty record; ValueError naming the field."""
    labels = record.get("labels")
    if not isinstance(labels, (list, tuple)) or not all(isinstance(x, str) for x in labels):
        raise ValueError(f"fit.uncertainty.labels = {labels!r} must be a list of names")
    try:
        C = np.asarray(record.get("covariance"), float)
    except (TypeError, ValueError):
        raise ValueError("fit.uncertainty.covariance must be a square matrix of numbers") from None
    n = len(labels)
    if C.shape != (n, n) or not np.all(np.isfinite(C)):
        raise ValueError(f"fit.uncertainty.covariance has shape {C.shape}; the {n} labels need "
                         f"a finite {n} x {n} matrix")
    level = record.get("level", 0.9)
    if not isinstance(level, (int, float)) or not 0 < level < 1:
        raise ValueError(f"fit.uncertainty.level = {level!r} must be in (0, 1)")
    q = record.get("quantile")
    if q is None:
        q = float(norm.ppf(0.5 + level / 2))
    return list(labels), C, float(level), float(q)


def propagate(inp, out, target: float, reference: Mapping[tuple[str, str], float], *,
              fd_step: float | None = None) -> dict[str, Any]:
    """``{"intervals_si", "intervals"}`` of the prediction ``out`` (an
    :class:`~slipfit.fits.fitting.predict.Outcome` that reached ``target``) from the fit's
    uncertainty record (``inp.uncertainty``); see the module docstring."""
    from .predict import solve_at

    rec = inp.uncertainty
    if rec.get("available") is False:
        return _unavailable(f"the fit's uncertainty record has no covariance: "
                            f"{rec.get('reason', 'not available')}")
    labels, C, level, q = covariance_of(rec)
    step = FD_STEP if fd_step is None else float(fd_step)
    cfg, params = inp.config, out.result.params
    legs = cfg.legs[:1] if cfg.symmetric else cfg.legs
    used, skipped = [], []
    for i, lab in enumerate(labels):
        name, _, leg = lab.partition(".")
        if name not in PARAM_NAMES or name not in cfg.used_params or (leg and leg not in cfg.legs):
            skipped.append({"label": lab, "why": "not a parameter this model keeps (the apex "
                            "speed is decided by the walking speed)" if name == "apex_speed"
                            else "not a parameter of this model"})
            continue
        used.append((i, lab, name, [leg] if leg else list(cfg.legs)))
    if not used:
        return _unavailable("no label of the fit's covariance is a kept model parameter: "
                            + ", ".join(s["label"] for s in skipped))
    scale = inp.scale
    base = _flat(out.result.gait.outputs_si(scale))
    keys = sorted(base, key=lambda k: (k[0], k[1] or ""))
    G = np.zeros((len(keys), len(used)))
    steps = {}
    for j, (_, lab, name, lab_legs) in enumerate(used):
        theta = float(inp.params.get(name, lab_legs[0]))
        h = step * max(abs(theta), FD_FLOOR)
        ys = []
        for sign in (1.0, -1.0):
            v = theta + sign * h
            p = inp.params.replace({name: {lg: v for lg in lab_legs}})
            ref = dict(reference)
            for lg in lab_legs:
                if (name, lg) in ref:
                    ref[(name, lg)] = v
            try:
                r = solve_at(out.problem, out.objective, p, out.result, target, ref)
            except ValueError as exc:  # a perturbed value outside the NLP's bounds
                return _unavailable(f"the prediction with {lab} = {v:.6g} is invalid: {exc}")
            if not r.solved:
                return _unavailable(f"the prediction with {lab} = {v:.6g} ({'+' if sign > 0 else '-'}"
                                    f"{h:.2g}) did not solve: {r.status}: {r.message}")
            ys.append(_flat(r.gait.outputs_si(scale)))
        for k, key in enumerate(keys):
            G[k, j] = (ys[0].get(key, math.nan) - ys[1].get(key, math.nan)) / (2 * h)
        steps[lab] = h
    idx = [i for i, *_ in used]
    Cs = C[np.ix_(idx, idx)]
    sd = np.sqrt(np.clip(np.einsum("kj,jl,kl->k", G, Cs, G), 0.0, None))
    intervals: dict[str, Any] = {}
    sds: dict[str, Any] = {}
    for (name, leg), s, in zip(keys, sd):
        if not math.isfinite(s):
            continue
        y = base[(name, leg)]
        iv = [y - q * float(s), y + q * float(s)]
        if leg is None:
            intervals[name], sds[name] = iv, float(s)
        else:
            intervals.setdefault(name, {})[leg] = iv
            sds.setdefault(name, {})[leg] = float(s)
    return {"intervals_si": intervals, "intervals": {
        "available": True,
        "method": ("delta method: central finite differences of re-solved predictions at the "
                   "walking speed (each kept parameter +- h, warm-started), SD = sqrt(g^T C g) with "
                   "the fit's covariance C, interval = value +- quantile x SD"),
        "level": level, "quantile": q, "labels": [lab for _, lab, *_ in used],
        "left_out": skipped, "fd_steps": steps, "sd_si": sds,
        "units": "SI, as outputs_si"}}
