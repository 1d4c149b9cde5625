"""The report's "What the fits estimate" section: per fit, whether it is over-determined (its
free quantities and data are counted in the first page's table), which parameters the data
determine (identifiability), the return-map stability, the plausibility checks outside their range, and the
law errors the thesis tabulates (touchdown angle, mu, COP displacement) beside the thesis' own.

Everything is read from the stored fit JSONs (``dof``, ``identifiability``, ``stability``,
``plausibility``, ``law_errors_pct``); nothing is recomputed here.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import pandas as pd

from ..subjects.datasets import thesis_error_tables
from .render import Block

#: The law errors of the thesis' Tables 4.3-4.6 as the fit JSON names them (``law_errors_pct``
#: keys) and as the thesis tables do (:func:`thesis_error_tables` keys).
LAW_ERROR_NAMES = {"theta_td": "theta_td", "cop_displacement": "cop_displacement", "mu": None}


def _determined(ident: Any) -> tuple[str, str, float | None]:
    """(determined parameters, weak ones, condition number) of an identifiability record."""
    if not isinstance(ident, dict) or not ident.get("params"):
        return "-", "-", None
    det = [p for p, v in ident["params"].items() if v.get("determined")]
    weak = [p for p, v in ident["params"].items() if not v.get("determined")]
    cond = ident.get("condition_number")
    return (", ".join(det) or "none"), (", ".join(weak) or "none"), (float(cond) if cond is not None else None)


def _stability(stab: Any) -> tuple[float | None, str]:
    """(largest |eigenvalue| of the return map, a word: stable / unstable / undefined: why)."""
    if not isinstance(stab, dict):
        return None, "not computed"
    rho = stab.get("spectral_radius")
    if rho is None:
        return None, str(stab.get("note") or "return map undefined")
    return float(rho), "stable" if stab.get("stable") else "unstable"


def _outside(plaus: Any) -> tuple[int, int, str]:
    """(checks inside, checks in all, the checks outside with their value and bounds)."""
    checks = (plaus or {}).get("checks") or [] if isinstance(plaus, dict) else []
    out = [c for c in checks if not c.get("inside", True)]
    def bound(v: Any, missing: str) -> str:
        return missing if v is None else f"{float(v):.3g}"

    text = "; ".join(f"{c['name']} = {c['value']:.3g} {c.get('unit') or ''}".rstrip()
                     + f" (range {bound(c.get('lower'), '-inf')} to {bound(c.get('upper'), 'inf')})"
                     for c in out)
    return len(checks) - len(out), len(checks), text or "none"


def _law_errors(doc: dict[str, Any]) -> dict[str, float]:
    """``{"theta_td.MP": %, ...}``: |relative error| of the law quantities the subject measured."""
    out = {}
    for name in LAW_ERROR_NAMES:
        for leg, v in ((doc.get("law_errors_pct") or {}).get(name) or {}).items():
            if isinstance(v, dict) and v.get("error_pct") is not None:
                out[f"{name}.{leg}"] = abs(float(v["error_pct"]))
    return out


def estimation_rows(fits: Sequence[Any]) -> pd.DataFrame:
    """One row per solved fit: whether it is over-determined (the counts are the first page's
    table, :func:`slipfit.fits.report.tables.dof_table`), identifiability, stability,
    plausibility, law errors."""
    rows = []
    for f in fits:
        if not f.solved:
            continue
        doc = f.data or {}
        dof = doc.get("dof") or {}
        det, weak, cond = _determined(doc.get("identifiability"))
        rho, word = _stability(doc.get("stability"))
        n_in, n_all, outside = _outside(doc.get("plausibility"))
        row = {"fit": f.label, "over-determined": dof.get("overdetermined"),
               "determined by the data": det, "not determined": weak, "condition number": cond,
               "largest abs(eig) of the return map": rho, "stability": word,
               "plausibility checks inside": f"{n_in}/{n_all}", "outside": outside}
        row.update({f"err {k} %": v for k, v in _law_errors(doc).items()})
        rows.append(row)
    return pd.DataFrame(rows)


def _thesis_law_medians(fits: Sequence[Any], table: pd.DataFrame) -> list[str]:
    """Our median law errors beside the thesis' (Tables 4.3-4.6, same subjects) where it has them."""
    notes = []
    for name, thesis_name in LAW_ERROR_NAMES.items():
        cols = [c for c in table.columns if c.startswith(f"err {name}.")]
        if not cols:
            continue
        ours = table[cols].to_numpy(float).ravel()
        ours = ours[np.isfinite(ours)]
        line = f"{name}: our median |error| {np.median(ours):.3g} % over {ours.size} values"
        laws = {(f.data or {}).get("model", {}).get("cop") for f in fits if f.solved}
        if thesis_name is not None and len(laws) == 1 and next(iter(laws)) in ("omega1", "omega2"):
            th = thesis_error_tables(next(iter(laws)), "sim")
            vals = [abs(v) for f in fits if f.solved and f.subject_id in th
                    for v in (th[f.subject_id].get(thesis_name) or {}).values()]
            if vals:
                line += (f"; thesis (Table 4.{5 if next(iter(laws)) == 'omega1' else 6}, Err_sim, "
                         f"same subjects) {np.median(vals):.3g} % over {len(vals)} values")
        notes.append(line)
    return notes


def estimation_blocks(fits: Sequence[Any]) -> list[Block]:
    """The report section (Markdown/HTML blocks) on what each fit estimates."""
    b: list[Block] = [("h2", "What the fits estimate")]
    table = estimation_rows(fits)
    if table.empty:
        b.append(("p", "No solved fit."))
        return b
    over = int(table["over-determined"].fillna(False).astype(bool).sum())
    stable = int((table["stability"] == "stable").sum())
    plaus = int(table["plausibility checks inside"].map(
        lambda s: s.split("/")[0] == s.split("/")[1]).sum())
    b.append(("p", f"Degrees of freedom, identifiability, stability and plausibility of every "
                   f"solved fit: {over} of {len(table)} are over-determined (more independent data "
                   f"than effective unknowns, counted in the first table), {stable} have a stable return map (largest |eigenvalue| < 1), "
                   f"{plaus} lie inside every plausibility check (slipfit.fits.fitting.plausibility). "
                   "'Determined by the data': parameters whose direction the data's sensitivity "
                   "matrix (implicit function theorem on the NLP) resolves."))
    law = _thesis_law_medians(fits, table)
    if law:
        b.append(("ul", law))
    b.append(("table", table))
    return b
