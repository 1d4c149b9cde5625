"""A cohort's summary beside the thesis: our six spatio-temporal errors beside Tables 4.3-4.6,
symmetry ratios beside Table 4.7, k~ of the more- vs less-paretic leg (``DIR/summary.json`` and
``DIR/summary.md``: :func:`write_summary`).

Errors in % (|.|); k~ = k l0/(m g) non-dimensional.
"""
from __future__ import annotations

import io
import math
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from slipfit.models.plausibility import warning_text
from slipfit.models.status import Status

from ..fitting.metrics import GOOD_ERROR_PCT, SPATIOTEMPORAL_OUTPUTS, median_and_share
from ..fitting.quality import quality_warnings
from ..subjects.datasets import (DATA_PACKAGE, LAWS, THESIS_HEADLINE_LAW, THESIS_TABLES,
                                 stroke_subject_id, stroke_table, thesis_error_tables, thesis_errors)
from .store import CohortStore, doc_input_warnings, now_iso, write_json_atomic, write_text_atomic
from .cv import is_cv_variant
from .variants import VARIANTS

#: The thesis' own acceptance band of a symmetry ratio r_model / r_data (line 3483-3484).
SYMMETRY_BAND = (0.7, 1.5)


def thesis_symmetry_table() -> pd.DataFrame:
    """Table 4.7 (p. 93, lines 3486-3515) as printed, plus ``subject``.

    Columns: row, speed_mps (Table 4.1's apex speed), ``<model>_<kind>_sl`` / ``_st`` for model in
    sharbafi_a, sharbafi_b (no kind), omega1, omega2 and kind in cum, sim: the step-length and
    step-time symmetry ratios r_model / r_data (r = MP / LP); NaN where the table has "-".
    ``subject`` (1-15) is matched by Table 4.1's apex speed (each of the 15 is distinct); the three
    rows of Sharbafi's subjects get <NA>.
    """
    text = resources.files(DATA_PACKAGE).joinpath("symmetry_table_4_7.csv").read_text(encoding="utf-8")
    df = pd.read_csv(io.StringIO(text))
    speeds = stroke_table()[["subject", "apex_speed_mps"]]
    subject = []
    for _, r in df.iterrows():
        if all(pd.isna(r[f"{law}_sim_sl"]) for law in LAWS):
            subject.append(pd.NA)
            continue
        hit = speeds[(speeds.apex_speed_mps - r.speed_mps).abs() < 5e-3]
        subject.append(int(hit.subject.iloc[0]) if len(hit) == 1 else pd.NA)
    df["subject"] = pd.array(subject, dtype="Int64")
    df.attrs["provenance"] = {"file": "symmetry_table_4_7.csv", "table": "4.7", "section": "4.3.1",
                              "page": 93, "lines": "3486-3515"}
    return df


def _six(table: Mapping[str, Any] | None, legs: Sequence[str]) -> dict[str, float] | None:
    """The thesis' six spatio-temporal errors (|%|) of one fit, as many of them as the subject
    had targets for (a lab trial on two plates lacks one double support); None when none."""
    if not table:
        return None
    out = {}
    for name in SPATIOTEMPORAL_OUTPUTS:
        row = table.get(name)
        if not isinstance(row, Mapping):
            continue
        for leg in legs:
            v = row.get(leg)
            if v is not None and math.isfinite(float(v)):
                out[f"{name}.{leg}"] = abs(float(v))
    return out or None


def _six_sum(six: Mapping[str, float] | None, legs: Sequence[str]) -> float | None:
    """Err_sim (the sum of the six errors), only when all six exist (else not comparable)."""
    if not six or len(six) < len(SPATIOTEMPORAL_OUTPUTS) * len(legs):
        return None
    return float(sum(six.values()))


def _pooled(per_subject: Mapping[str, Mapping[str, float] | None]) -> dict[str, Any]:
    med, share, n_errors = median_and_share(v for six in per_subject.values() if six
                                             for v in six.values())
    if n_errors == 0:
        return {"median_pct": None, "share_below_10": None, "n_errors": 0, "n_subjects": 0}
    return {"median_pct": med, "share_below_10": share, "n_errors": n_errors,
            "n_subjects": sum(1 for six in per_subject.values() if six)}


def _k_pair(params: Mapping[str, Any] | None, legs: Sequence[str]) -> dict[str, float] | None:
    k = (params or {}).get("k")
    if k is None:
        return None
    a, b = (k.get(legs[0]), k.get(legs[1])) if isinstance(k, Mapping) else (k, k)
    if a is None or b is None or not b:
        return None
    return {legs[0]: float(a), legs[1]: float(b), "ratio": float(a) / float(b)}


def _k_interval(doc: Mapping[str, Any], legs: Sequence[str]) -> dict[str, Any] | None:
    """The fit's interval of k.legs[0] / k.legs[1] (its ``uncertainty.ratios``), or None."""
    u = doc.get("uncertainty") or {}
    r = (u.get("ratios") or {}).get(f"k.{legs[0]}/k.{legs[1]}") if u.get("available") else None
    if not r:
        return None
    return {"lower": r["lower"], "upper": r["upper"], "excludes_1": r["excludes_1"],
            "level": u.get("level")}


def _median(values: Sequence[float | None]) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else None


def _share_in_band(values: Sequence[float | None]) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    lo, hi = SYMMETRY_BAND
    return float(np.mean([lo < x < hi for x in v])) if v else None


def _thesis_rows(law: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for kind in ("sim", "cum"):
        tables = thesis_error_tables(law, kind)
        out[kind] = {sid: _six(t, ("MP", "LP")) for sid, t in tables.items()}
        df = thesis_errors(law, kind)
        out[f"k_{kind}"] = {stroke_subject_id(int(r.subject)): {"MP": float(r.k_MP), "LP": float(r.k_LP),
                                                                "ratio": float(r.k_MP) / float(r.k_LP)}
                            for _, r in df.iterrows()}
    sym = thesis_symmetry_table()
    out["symmetry"] = {}
    for _, r in sym.iterrows():
        if pd.isna(r.subject):
            continue
        out["symmetry"][stroke_subject_id(int(r.subject))] = {
            kind: {"step_length": _nan_none(r[f"{law}_{kind}_sl"]), "step_time": _nan_none(r[f"{law}_{kind}_st"])}
            for kind in ("cum", "sim")}
    return out


def _nan_none(v: Any) -> float | None:
    return None if v is None or pd.isna(v) else float(v)


def fit_quality(doc: Mapping[str, Any]) -> list[dict[str, str]]:
    """A stored fit's quality warnings: as stored, or (older stores) judged now."""
    if "quality_warnings" in doc:
        return list(doc["quality_warnings"] or [])
    return quality_warnings(doc)


def _variant_summary(variant: str, docs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    law = variant if variant in THESIS_TABLES else THESIS_HEADLINE_LAW
    thesis = _thesis_rows(law)
    per_subject = []
    ours: dict[str, Any] = {}
    statuses: dict[str, int] = {}
    for d in docs:
        sid = d["subject_id"]
        legs = list((d.get("subject") or {}).get("legs") or ("MP", "LP"))
        statuses[d["status"]] = statuses.get(d["status"], 0) + 1
        solved = d["status"] == Status.SOLVED
        six = _six(d.get("errors_pct"), legs) if solved else None
        ours[sid] = six
        sym = d.get("symmetry") or {}
        per_subject.append({
            "subject_id": sid, "status": d["status"], "reason": d.get("message"),
            "errors_pct": six, "err_sim_sum_pct": _six_sum(six, legs),
            "thesis_sim_pct": thesis["sim"].get(sid), "thesis_cum_pct": thesis["cum"].get(sid),
            "thesis_sim_sum_pct": sum(thesis["sim"][sid].values()) if thesis["sim"].get(sid) else None,
            "k": _k_pair(d.get("params"), legs) if solved else None,
            "k_ratio_interval": _k_interval(d, legs) if solved else None,
            "thesis_k_sim": thesis["k_sim"].get(sid),
            "symmetry": {n: _nan_none((sym.get(n) or {}).get("ratio")) for n in sym} if solved else None,
            "thesis_symmetry": thesis["symmetry"].get(sid),
            "quality_warnings": fit_quality(d) if solved else [],
            "input_warnings": doc_input_warnings(d),
        })
    with_thesis = [p["subject_id"] for p in per_subject if p["errors_pct"] and p["thesis_sim_pct"]]
    k_ratios = [p["k"]["ratio"] for p in per_subject if p["k"]]
    thesis_k = [v["ratio"] for v in thesis["k_sim"].values()]
    sym_ours = {n: [p["symmetry"].get(n) for p in per_subject if p["symmetry"]] for n in ("step_length", "step_time")}
    sym_thesis = {kind: {n: [v[kind][n] for v in thesis["symmetry"].values()] for n in ("step_length", "step_time")}
                  for kind in ("sim", "cum")}
    return {
        "variant": variant, "n_subjects": len(docs), "statuses": statuses,
        "thesis_law": law, "thesis_tables": {**THESIS_TABLES[law], "symmetry": "Table 4.7"},
        "thesis_note": None if variant in THESIS_TABLES else
        f"the thesis fitted no {variant!r} model: compared with its Omega2 (its better model)",
        "errors": {
            "ours": _pooled(ours),
            "thesis_sim_all": _pooled(thesis["sim"]),
            "thesis_cum_all": _pooled(thesis["cum"]),
            "ours_same_subjects": _pooled({s: ours[s] for s in with_thesis}),
            "thesis_sim_same_subjects": _pooled({s: thesis["sim"][s] for s in with_thesis}),
            "thesis_cum_same_subjects": _pooled({s: thesis["cum"].get(s) for s in with_thesis}),
            "threshold_pct": GOOD_ERROR_PCT,
        },
        "k_mp_lp": {"median_ratio": _median(k_ratios),
                    "share_first_leg_stiffer": float(np.mean([r > 1 for r in k_ratios])) if k_ratios else None,
                    "n_with_interval": sum(1 for p in per_subject if p["k_ratio_interval"]),
                    "n_interval_excludes_1": sum(1 for p in per_subject if (p["k_ratio_interval"] or {}).get("excludes_1")),
                    "n_interval_above_1": sum(1 for p in per_subject if (p["k_ratio_interval"] or {}).get("lower", 0) > 1),
                    "thesis_sim_median_ratio": _median(thesis_k),
                    "thesis_sim_share_mp_stiffer": float(np.mean([r > 1 for r in thesis_k]))},
        "symmetry": {"band": list(SYMMETRY_BAND),
                     "ours": {n: {"median": _median(v), "share_in_band": _share_in_band(v)} for n, v in sym_ours.items()},
                     "thesis": {kind: {n: {"median": _median(v), "share_in_band": _share_in_band(v)}
                                       for n, v in t.items()} for kind, t in sym_thesis.items()}},
        "n_quality_warned": sum(bool(p["quality_warnings"]) for p in per_subject),
        "n_input_warned": sum(bool(p["input_warnings"]) for p in per_subject),
        "per_subject": per_subject,
    }


def cohort_summary(docs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Summary of stored fit documents, per model variant (see :func:`write_summary`)."""
    by_variant: dict[str, list[Mapping[str, Any]]] = {}
    for d in docs:
        if is_cv_variant(d["model_variant"]):  # cross-validation fits: cv_summary.json (.cv)
            continue
        by_variant.setdefault(d["model_variant"], []).append(d)
    order = [v for v in VARIANTS if v in by_variant] + sorted(set(by_variant) - set(VARIANTS))
    for v in order:
        by_variant[v] = sorted(by_variant[v], key=lambda d: str(d["subject_id"]))
    return {"generated": now_iso(),
            "baseline": "thesis Err_sim (Table 4.6, Omega2): median 32.2 %, share below 10 % 0.20; "
                        "Omega1 (Table 4.5): 59.3 %, 0.06 (fits/subjects/data/README.md)",
            "errors": "|100 (model - data) / data| of step_length, single_support, double_support per "
                      "leg (step length and double support keyed by the leading leg), %",
            "symmetry_ratio": "r_model / r_data with r = MP / LP (first leg / second leg); Table 4.7",
            "variants": {v: _variant_summary(v, by_variant[v]) for v in order}}


def format_number(v: Any, fmt: str = ".1f") -> str:
    """``v`` formatted with ``fmt``, or ``-`` for a missing or non-finite value."""
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def _md_variant(s: Mapping[str, Any]) -> list[str]:
    e = s["errors"]
    tt = s["thesis_tables"]
    lines = [f"## {s['variant']}", "",
             "statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(s["statuses"].items()))
             + f" (of {s['n_subjects']})", ""]
    if s["thesis_note"]:
        lines += [f"*{s['thesis_note']}*", ""]
    lines += ["| six spatio-temporal errors | median % | share < 10 % | subjects |", "|---|---|---|---|"]
    for key, label in (("ours", "ours (solved subjects)"),
                       ("thesis_sim_all", f"thesis sim, {tt['sim']}, all"),
                       ("thesis_cum_all", f"thesis cum, {tt['cum']}, all"),
                       ("ours_same_subjects", "ours, subjects in both"),
                       ("thesis_sim_same_subjects", f"thesis sim, {tt['sim']}, same subjects"),
                       ("thesis_cum_same_subjects", f"thesis cum, {tt['cum']}, same subjects")):
        r = e[key]
        lines.append(f"| {label} | {format_number(r['median_pct'])} | {format_number(r['share_below_10'], '.2f')} | {r['n_subjects']} |")
    k = s["k_mp_lp"]
    lines += ["", f"k~ first/second leg (MP/LP): median ratio ours {format_number(k['median_ratio'], '.2f')} "
              f"(first leg stiffer in {format_number(k['share_first_leg_stiffer'], '.2f')}), thesis sim "
              f"{format_number(k['thesis_sim_median_ratio'], '.2f')} ({format_number(k['thesis_sim_share_mp_stiffer'], '.2f')}). "
              f"With its confidence interval in {k['n_with_interval']} fits: the interval excludes 1 in "
              f"{k['n_interval_excludes_1']} ({k['n_interval_above_1']} with the first leg stiffer).", ""]
    sy = s["symmetry"]
    lines += [f"symmetry r_model/r_data, share in ({sy['band'][0]}, {sy['band'][1]}): step length ours "
              f"{format_number(sy['ours']['step_length']['share_in_band'], '.2f')}, thesis sim "
              f"{format_number(sy['thesis']['sim']['step_length']['share_in_band'], '.2f')}; step time ours "
              f"{format_number(sy['ours']['step_time']['share_in_band'], '.2f')}, thesis sim "
              f"{format_number(sy['thesis']['sim']['step_time']['share_in_band'], '.2f')}.", ""]
    head = ["subject", "status"]
    cols = [("step_length", "sl"), ("single_support", "ss"), ("double_support", "ds")]
    head += [f"{short} {leg}" for _, short in cols for leg in ("MP", "LP")]
    head += ["sum", "k MP", "k LP", "k ratio (thesis)", "r_sl (thesis)", "r_sT (thesis)"]
    lines += ["errors %: ours (thesis sim)", "", "| " + " | ".join(head) + " |",
              "|" + "---|" * len(head)]
    for p in s["per_subject"]:
        ours, th = p["errors_pct"] or {}, p["thesis_sim_pct"] or {}
        keys = list(ours) if ours else [f"{n}.{leg}" for n, _ in cols for leg in ("MP", "LP")]
        cells = [p["subject_id"], p["status"]]
        cells += [f"{format_number(ours.get(k))} ({format_number(th.get(k))})" for k in keys]
        cells.append(f"{format_number(p['err_sim_sum_pct'])} ({format_number(p['thesis_sim_sum_pct'])})")
        kk, tk = p["k"] or {}, p["thesis_k_sim"] or {}
        vals = list(kk.values())
        cells += [format_number(vals[0] if vals else None, ".2f"), format_number(vals[1] if vals else None, ".2f"),
                  f"{format_number(kk.get('ratio'), '.2f')} ({format_number(tk.get('ratio'), '.2f')})"]
        sym, tsym = p["symmetry"] or {}, ((p["thesis_symmetry"] or {}).get("sim") or {})
        cells += [f"{format_number(sym.get(n), '.2f')} ({format_number(tsym.get(n), '.2f')})" for n in ("step_length", "step_time")]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    warned = [p for p in s["per_subject"] if p.get("quality_warnings")]
    if warned:
        n_ok = sum(p["status"] == Status.SOLVED for p in s["per_subject"])
        lines += ["", f"quality warnings ({len(warned)} of {n_ok} solved fits; "
                      f"slipfit.fits.fitting.quality):", ""]
        lines += [f"- {p['subject_id']}: {warning_text(p['quality_warnings'])}" for p in warned]
    lines += _input_warning_lines(s["per_subject"])
    bad = [p for p in s["per_subject"] if p["status"] != Status.SOLVED]
    if bad:
        lines += ["", "not solved:", ""]
        lines += [f"- {p['subject_id']}: {p['status']}: {(p['reason'] or '')[:300]}" for p in bad]
    return lines + [""]


def _input_warning_lines(per_subject: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown list of the subjects whose data carry input warnings (e.g. a walking speed that
    its own stride contradicts), or nothing."""
    warned = [p for p in per_subject if p.get("input_warnings")]
    if not warned:
        return []
    lines = ["", f"input warnings ({len(warned)} of {len(per_subject)} subjects; the data as given, "
                 "slipfit.models.plausibility):", ""]
    return lines + [f"- {p['subject_id']}: {warning_text(p['input_warnings'])}" for p in warned]


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """``summary.md`` text of a :func:`cohort_summary`."""
    lines = ["# Cohort summary", "", f"generated {summary['generated']}", "",
             f"- errors: {summary['errors']}", f"- symmetry: {summary['symmetry_ratio']}",
             f"- baseline: {summary['baseline']}", ""]
    for s in summary["variants"].values():
        lines += _md_variant(s)
    return "\n".join(lines)


def write_summary(out: str | Path) -> dict[str, Any]:
    """Summarise every fit stored in ``out``; writes ``summary.json`` and ``summary.md``.

    Per variant: the six spatio-temporal |errors| (%) per subject beside the thesis' (sim: Tables
    4.5/4.6, cum: 4.3/4.4), their median and share below 10 % (ours over solved subjects, the
    thesis' over all 15 and over the subjects both have), symmetry ratios r_model/r_data beside
    Table 4.7, and k~ of the first (MP) vs second (LP) leg with the median MP/LP ratio.
    """
    store = CohortStore(out)
    summary = cohort_summary(store.fits())
    write_json_atomic(store.root / "summary.json", summary)
    write_text_atomic(store.root / "summary.md", summary_markdown(summary))
    return summary
