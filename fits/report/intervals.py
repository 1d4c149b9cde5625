"""The report's "How sure the estimates are" section: per fit, the confidence interval of every
free quantity and of the per-leg parameter ratios (the thesis' clinical question for the stroke
cohort: is the more-paretic leg stiffer, k.MP / k.LP > 1?), and how many fits' intervals exclude 1.

Read from the stored fit JSONs' ``uncertainty`` record (:mod:`slipfit.fits.fitting.uncertainty`);
nothing is recomputed here.
"""
from __future__ import annotations

from typing import Any, Sequence

import pandas as pd

from .render import Block


def _interval(rec: dict[str, Any]) -> str:
    return f"{rec['value']:.4g} [{rec['lower']:.4g}, {rec['upper']:.4g}]"


def interval_rows(fits: Sequence[Any]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(parameters table, ratios table): one row per solved fit with intervals; the ratios table
    one row per fit and ratio (value, interval, whether it excludes 1)."""
    prow, rrow = [], []
    for f in fits:
        if not f.solved:
            continue
        u = (f.data or {}).get("uncertainty") or {}
        if not u.get("available"):
            prow.append({"fit": f.label, "intervals": u.get("reason", "not computed")})
            continue
        row = {"fit": f.label, "noise": u.get("noise")}
        for lab, rec in u["params"].items():
            row[lab] = _interval(rec) if rec.get("se") is not None else "at bound"
        prow.append(row)
        for name, rec in (u.get("ratios") or {}).items():
            rrow.append({"fit": f.label, "subject": f.subject_id, "ratio": name,
                         "value": rec["value"], "lower": rec["lower"], "upper": rec["upper"],
                         "excludes 1": rec["excludes_1"]})
    return pd.DataFrame(prow), pd.DataFrame(rrow)


def ratio_headline(ratios: pd.DataFrame, name: str = "k") -> str | None:
    """One sentence: in how many fits the interval of the ``name`` ratio excludes 1, and which way."""
    if ratios.empty:
        return None
    r = ratios[ratios["ratio"].str.startswith(f"{name}.")]
    if r.empty:
        return None
    above = int(((r["lower"] > 1)).sum())
    below = int(((r["upper"] < 1)).sum())
    label = r["ratio"].iloc[0]
    return (f"{label}: the interval excludes 1 in {above + below} of {len(r)} fits "
            f"({above} above 1, {below} below); in the other {len(r) - above - below} the data "
            "do not tell the legs' values apart.")


def interval_blocks(fits: Sequence[Any]) -> list[Block]:
    """The report section (Markdown/HTML blocks) on the fits' confidence intervals."""
    b: list[Block] = [("h2", "How sure the estimates are")]
    params, ratios = interval_rows(fits)
    if params.empty:
        b.append(("p", "No solved fit."))
        return b
    level = next(((f.data or {}).get("uncertainty", {}).get("level") for f in fits
                  if f.solved and ((f.data or {}).get("uncertainty") or {}).get("available")), None)
    b.append(("p", "Confidence intervals"
                   + (f" ({100 * level:.0f} %)" if level else "")
                   + " of the free quantities (non-dimensional, as the fit's params) by the "
                     "Gauss-Newton sandwich on the implicit-function-theorem Jacobian "
                     "(slipfit.fits.fitting.uncertainty); the noise level of the data is named "
                     "per fit (stated, the subject's spread, or estimated from the residuals, "
                     "with a Student-t quantile). A parameter at its fit bound has none."))
    head = ratio_headline(ratios)
    if head:
        b.append(("p", head))
    if not ratios.empty:
        b.append(("table", ratios))
    b.append(("table", params))
    return b
