"""Fit quality: named warnings of a solved fit that fits its data poorly or walks implausibly.

A fit's status is SPEC's ("solved" when its gait was re-simulated and verified); this module
says what a biomechanist would object to in a solved fit, as ``quality_warnings`` (a list of
``{"code", "message"}``) in the fit's JSON, the CLI summary, the cohort summary and the first
page of the report.  :func:`quality_warnings` reads only a fit document
(:meth:`~slipfit.fits.fitting.result.FitResult.to_dict`) and its re-simulated gait, so it judges
any fit whatever constraints produced it.

Codes
-----
``large_errors``        targets missed by more than :data:`LARGE_ERROR_PCT`
``poor_curve_fit``      a GRF curve's adjusted R^2 below :data:`POOR_R2`
``at_bound``            free quantities stopped by their fit bounds (touchdown angles first)
``not_overdetermined``  no more independent data than free quantities (the fit interpolates)
``leg_unloaded``        a leg's vertical force in its own single support below
                        :data:`slipfit.models.plausibility.OWN_STANCE_FY_BW`
``cop_backwards``       the COP travels backwards under the foot
``cop_off_foot``        the COP travels further than a foot length
``td_angle_range``      touchdown angles outside 1-25 deg (the thesis bounds them to 1-20 deg)
``com_bounce``          COM vertical excursion above a walking range
``fore_aft_force``      fore-aft GRF beyond a walking range

The ranges of the gait are :mod:`slipfit.models.plausibility`'s; the two thresholds of the fit to
its data are here.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from slipfit.models import plausibility as pl
from slipfit.models.case import ApexState
from slipfit.models.laws import TOUCHDOWN_LAWS
from slipfit.models.params import ModelConfig, Params
from slipfit.models.simulate import Gait, simulate
from slipfit.models.status import Status

from .metrics import GOOD_ERROR_PCT

#: A target missed by more than this (%, |relative error|, SPEC section 7) makes a warning:
#: twice the thesis' "good" error (:data:`slipfit.fits.fitting.metrics.GOOD_ERROR_PCT`).
LARGE_ERROR_PCT = 2 * GOOD_ERROR_PCT
#: A GRF curve whose adjusted R^2 (SPEC section 7) is below this is not reproduced.
POOR_R2 = 0.5


def resimulate(fit: Mapping[str, Any], method: str = "rk") -> Gait:
    """Simulate one stride (two steps) of a fit document from its model, parameters and apex.

    Raises ValueError when the fit has no solution or its fields are invalid."""
    if fit.get("params") is None or fit.get("apex") is None or fit.get("model") is None:
        raise ValueError(f"fit {fit.get('subject_id')!r} (status {fit.get('status')!r}) has no "
                         f"solution to simulate")
    config = ModelConfig.from_dict(fit["model"])
    params = Params.from_dict(fit["params"], config.legs, symmetric=config.symmetric)
    apex = ApexState.from_dict(fit["apex"], config.legs)
    return simulate(config, params, apex, 2, method=method)


def _w(code: str, message: str) -> dict[str, str]:
    return {"code": code, "message": message}


def _legs_text(values: Mapping[str, float], fmt: str = ".3g", unit: str = "") -> str:
    return ", ".join(f"{leg} {v:{fmt}}{unit}" for leg, v in values.items())


def _data_warnings(doc: Mapping[str, Any]) -> list[dict[str, str]]:
    out = []
    big = []
    for name, row in (doc.get("errors_pct") or {}).items():
        items = row.items() if isinstance(row, Mapping) else [(None, row)]
        for leg, e in items:
            if e is not None and math.isfinite(e) and e > LARGE_ERROR_PCT:
                big.append(f"{name}{'.' + leg if leg else ''} {e:.0f} %")
    if big:
        out.append(_w("large_errors", f"targets missed by more than {LARGE_ERROR_PCT:g} %: "
                                      + ", ".join(big)))
    poor = []
    for leg, row in (doc.get("r2") or {}).items():
        for comp in ("fy", "fx"):
            v = (row or {}).get(comp)
            if v is not None and math.isfinite(v) and v < POOR_R2:
                poor.append(f"{comp}.{leg} {v:.2f}")
    if poor:
        out.append(_w("poor_curve_fit", f"GRF curves not reproduced (adjusted R^2 below "
                                        f"{POOR_R2:g}): " + ", ".join(poor)))
    bounds = doc.get("at_bounds") or []
    if bounds:
        # the touchdown laws' parameters first (their records): an angle at its bound matters most
        td = {p.name for law in TOUCHDOWN_LAWS.values() for p in law.params}
        bounds = sorted(bounds, key=lambda b: str(b.get("param", "")).split(".")[0] not in td)
        out.append(_w("at_bound", "stopped by their fit bounds (the data pull them further): "
                                  + ", ".join(f"{b['param']} = {b['value']:.4g} at its {b['side']} "
                                              f"bound" for b in bounds)))
    dof = doc.get("dof") or {}
    if dof.get("overdetermined") is False:
        out.append(_w("not_overdetermined", f"{len(dof.get('free') or [])} free quantities for "
                                            f"{dof.get('n_data')} independent data: the fit "
                                            f"interpolates, its errors say nothing of the model"))
    return out


def _gait_warnings(outputs: Mapping[str, Any], gait: Gait | None) -> list[dict[str, str]]:
    out = [_w(f.code, f.message) for f in pl.check_gait_outputs(outputs)]
    if gait is None or not gait.ok:
        return out
    unloaded, fx_peak = {}, {}
    for leg in gait.config.legs:
        own = [ph.fy[leg] for ph in gait.phases if tuple(ph.legs) == (leg,) and len(ph.t)]
        if own:
            m = max(float(min(np.min(f) for f in own)), 0.0)  # springs never pull: -0.0 is 0
            if pl.OWN_STANCE_FY_BW.level(m):
                unloaded[leg] = m
        fx = [np.max(np.abs(ph.fx[leg])) for ph in gait.phases if leg in ph.legs and len(ph.t)]
        if fx and pl.PEAK_FX_BW.level(float(max(fx))):
            fx_peak[leg] = float(max(fx))
    if unloaded:
        out.append(_w("leg_unloaded", f"a leg is unloaded in its own single support: vertical "
                                      f"force down to {_legs_text(unloaded, '.2f', ' BW')} "
                                      f"(walking: 0.6-0.8 BW at mid-stance)"))
    if fx_peak:
        out.append(_w("fore_aft_force", f"fore-aft GRF up to {_legs_text(fx_peak, '.2f', ' BW')} "
                                        f"(walking: 0.15-0.3 BW)"))
    return out


def quality_warnings(doc: Mapping[str, Any], gait: Gait | None = None) -> list[dict[str, str]]:
    """Named quality warnings of a fit document (empty for a fit that is not solved).

    Parameters
    ----------
    doc : mapping
        A fit's JSON (``FitResult.to_dict()``, or a stored one): ``status``, ``outputs``
        (non-dimensional), ``errors_pct``, ``r2``, ``at_bounds``, optionally ``dof``.
    gait : Gait, optional
        Its re-simulated gait; re-simulated from ``doc`` when not given.
    """
    if doc.get("status") != Status.SOLVED:
        return []
    if gait is None:
        try:
            gait = resimulate(doc)
        except (ValueError, RuntimeError):
            gait = None
    out = _data_warnings(doc) + _gait_warnings(doc.get("outputs") or {}, gait)
    if gait is None or not gait.ok:
        out.append(_w("not_resimulated", "the stored solution could not be re-simulated: its "
                                         "gait was not checked"))
    return out
