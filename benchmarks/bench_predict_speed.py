"""Benchmark: predict the fast walk (C5) of each Schreiber & Moissenet 2019 participant from a fit of
their comfortable walk (C4), at the C5 trial's measured walking speed.

For each participant: ingest both trials (``slipfit.fits.ingest.ingest``, mass from
anthropometrics.csv, leg length estimated from the data), fit C4 (one start, identifiability off)
with the real-walking defaults (tan COP law, Duffing spring, angle touchdown) and with VBLA
touchdown (rho free per leg instead of the touchdown angles), predict C5 with
``slipfit.fits.fitting.predict.predict`` at the C5 subject's walking speed (mean pelvis-marker
velocity), and compare stance per foot, the plate step's double support and step length (keyed
by C5's leading foot) with the C5 facts computed independently from the files
(tests/_lab_facts.py, the README's method).  Baseline: the C4 facts copied.  Also ``oracle
angle``: the angle model predicted with C5's measured touchdown angle as both legs' reference
(what an angle-speed law would have to supply), to separate the angle law's error from the
spring model's.

Measured (commit b134ae9, 1 start, 2 shared cores): 2014004 (1.20 -> 1.66 m/s) and 2014007
(0.92 -> 1.35 m/s) reached; default median |error| 6.9 % (C4 baseline 24.9 %): stance -5 to -8 %,
double support +-21..25 %, step length -5 / +2.5 %; oracle angle: step length -1.6 / +4.6 %;
vbla reached 2014004 only (2014007 stopped at 1.29 m/s; an earlier jump-only build with IPOPT
tol 1e-6 reached it).  2014001 (1.44 -> 2.19 m/s, Froude 0.53) not reached by any variant
(closest 2.06 m/s; a single-support vertical force reaches 0 there: no walking gait of the
fitted legs beyond).  An unreached speed costs minutes (MAX_SOLVES solves per strategy).

Run: ``python benchmarks/bench_predict_speed.py [--shared DIR] [--variants default,vbla,oracle]
[--json OUT.json]``.  Needs the shared data folder (``$SLIPFIT_SHARED`` or ``../shared``).
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
import _lab_facts as lf  # noqa: E402  (independent facts, no slipfit code)

from slipfit.fits.fitting.fit import fit  # noqa: E402
from slipfit.fits.fitting.options import REAL_WALKING_DEFAULTS  # noqa: E402
from slipfit.fits.fitting.predict import predict  # noqa: E402
from slipfit.fits.ingest import IngestWarning  # noqa: E402
from slipfit.fits.ingest.pipeline import ingest  # noqa: E402

VARIANTS = ("default", "vbla", "vbla_raw", "oracle")


def fit_options(variant: str, subject: dict) -> dict[str, Any]:
    """Fit options of a variant: the real-walking defaults, or them with VBLA touchdown
    (``vbla_raw``: the un-normalised velocity of SPEC sec. 5, whose angle grows with the speed;
    the normalised one follows only the velocity's direction)."""
    if variant not in ("vbla", "vbla_raw"):
        return {}
    d = copy.deepcopy(REAL_WALKING_DEFAULTS)
    have = set(subject["targets"]) | {"speed"}
    model = {"cop": "tan", "touchdown": "vbla", "vbla_normalised": variant == "vbla"}
    return {"model": model, "params": {**d["params"], "rho": 0.3},
            "free": ["rho" if f == "td_angle" else f for f in d["free"]],
            "targets": [t for t in d["targets"] if t in have], "weights": d["weights"]}


def rows_of(result: dict, f4, f5) -> list[dict[str, Any]]:
    """Predicted vs measured C5 quantities, and the C4-copied baseline."""
    o = result.get("outputs_si") or {}
    lead = f5.leading
    pairs = [("stance_time.L", ("stance_time", "L"), f5.stance["L"], f4.stance["L"]),
             ("stance_time.R", ("stance_time", "R"), f5.stance["R"], f4.stance["R"]),
             (f"double_support.{lead}", ("double_support", lead), f5.double_support, f4.double_support),
             (f"step_length.{lead}", ("step_length", lead), f5.step_length, f4.step_length)]
    out = []
    for label, (name, leg), meas, base in pairs:
        pred = (o.get(name) or {}).get(leg)
        out.append({"quantity": label, "predicted": pred, "measured": meas, "baseline": base,
                    "error_pct": None if pred is None else 100 * (pred / meas - 1),
                    "baseline_error_pct": 100 * (base / meas - 1)})
    return out


def run(shared: Path, variants: list[str], only: list[str] | None = None) -> dict[str, Any]:
    lab = shared / "data" / "real" / "schreiber_moissenet2019_dev"
    mass = lf.masses(lab)
    trials = {t[0]: t for t in lf.schreiber_trials(lab)}
    out: dict[str, Any] = {"trials": []}
    for c4 in sorted(n for n in trials if "_C4_" in n):
        sid = c4.split("_")[0]
        if only and sid not in only:
            continue
        c5 = next(n for n in sorted(trials) if n.startswith(sid + "_C5_"))
        subj = {}
        for n in (c4, c5):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", IngestWarning)
                subj[n] = ingest(list(trials[n][1:4]), mass[sid])
        f4 = lf.trial_facts(*trials[c4][1:4], mass[sid])
        f5 = lf.trial_facts(*trials[c5][1:4], mass[sid])
        V = subj[c5]["speed_mps"]
        fits: dict[str, Any] = {}
        for variant in variants:
            base = "default" if variant == "oracle" else variant
            if base not in fits:
                t0 = time.perf_counter()
                fits[base] = fit(subj[c4], starts=1, identifiability=False,
                                 **fit_options(base, subj[c4]))
                fits[base + ":wall"] = time.perf_counter() - t0
            res = fits[base]
            rec: dict[str, Any] = {"c4": c4, "c5": c5, "variant": variant, "speed_c4_mps": subj[c4]["speed_mps"],
                                   "speed_c5_mps": V, "fit_status": str(res.status),
                                   "fit_wall_s": fits[base + ":wall"]}
            if not res.solved:
                rec.update(status="fit failed", message=res.message)
                out["trials"].append(rec)
                print(f"{c4} [{variant}] fit failed: {res.message[:300]}", flush=True)
                continue
            kw = {}
            if variant == "oracle":
                th = subj[c5]["targets"]["theta_td"]
                v = float(next(iter(th.values())))
                kw["touchdown_reference"] = {leg: v for leg in res.subject.legs}
            t0 = time.perf_counter()
            r = predict(res, walking_speed=V, intervals=False, **kw)
            rec.update(status=r["status"], message=r["message"], wall_s=time.perf_counter() - t0,
                       prediction=r["prediction"], params=r.get("params"),
                       fit_params=res.to_dict()["params"], rows=rows_of(r, f4, f5))
            out["trials"].append(rec)
            print(f"{c4} -> {c5} [{variant}] {r['status']} in {rec['wall_s']:.1f} s: "
                  f"{r['message'][:160]}", flush=True)
    out["summary"] = summary(out["trials"])
    return out


def summary(trials: list[dict]) -> dict[str, Any]:
    """Median |error| per variant over every compared quantity (and per quantity kind) of the
    trials whose speed the prediction reached, the baseline's (same trials) beside it."""
    out: dict[str, Any] = {}
    for variant in sorted({t["variant"] for t in trials}):
        rows = [r for t in trials if t["variant"] == variant and t["status"] == "solved"
                for r in t.get("rows", []) if r["error_pct"] is not None]
        kinds = sorted({r["quantity"].split(".")[0] for r in rows})
        out[variant] = {
            "n": len(rows),
            "median_abs_error_pct": statistics.median(abs(r["error_pct"]) for r in rows) if rows else None,
            "median_abs_baseline_error_pct": statistics.median(abs(r["baseline_error_pct"]) for r in rows)
            if rows else None,
            "by_quantity": {k: {
                "median_abs_error_pct": statistics.median(abs(r["error_pct"]) for r in rows
                                                          if r["quantity"].startswith(k)),
                "median_abs_baseline_error_pct": statistics.median(abs(r["baseline_error_pct"])
                                                                   for r in rows if r["quantity"].startswith(k))}
                for k in kinds},
            "reached": sum(t["status"] == "solved" for t in trials if t["variant"] == variant),
            "trials": sum(1 for t in trials if t["variant"] == variant)}
    return out


def markdown(result: dict[str, Any]) -> str:
    lines = ["| C4 -> C5 | variant | status | quantity | predicted | measured | error % | baseline (C4) error % |",
             "|---|---|---|---|---|---|---|---|"]
    for t in result["trials"]:
        for r in t.get("rows", []):
            p = "-" if r["predicted"] is None else f"{r['predicted']:.3f}"
            e = "-" if r["error_pct"] is None else f"{r['error_pct']:+.1f}"
            lines.append(f"| {t['c4']} -> {t['c5']} ({t['speed_c4_mps']:.2f} -> {t['speed_c5_mps']:.2f} m/s) "
                         f"| {t['variant']} | {t['status']} | {r['quantity']} | {p} | {r['measured']:.3f} "
                         f"| {e} | {r['baseline_error_pct']:+.1f} |")
    lines.append("")
    for v, s in result["summary"].items():
        by = "; ".join(f"{k} {x['median_abs_error_pct']:.1f} % (baseline {x['median_abs_baseline_error_pct']:.1f} %)"
                       for k, x in s["by_quantity"].items())
        if not s["n"]:
            lines.append(f"- {v}: speed reached in {s['reached']}/{s['trials']} trials; no value to compare")
            continue
        lines.append(f"- {v}: speed reached in {s['reached']}/{s['trials']} trials; median |error| "
                     f"{s['median_abs_error_pct']:.1f} % (baseline {s['median_abs_baseline_error_pct']:.1f} %) "
                     f"over {s['n']} values of the reached trials; {by}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=os.environ.get("SLIPFIT_SHARED") or str(HERE.parents[1] / "shared"))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--json", default=None, help="write the per-trial records as JSON")
    ap.add_argument("--participants", default="", help="comma-separated participant ids (default all)")
    a = ap.parse_args(argv)
    variants = [v for v in a.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        ap.error(f"--variants {','.join(bad)}: choose from {','.join(VARIANTS)}")
    t0 = time.perf_counter()
    result = run(Path(a.shared), variants, [p for p in a.participants.split(",") if p] or None)
    print(markdown(result))
    print(f"total {time.perf_counter() - t0:.0f} s")
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=1, default=str))


if __name__ == "__main__":
    main()
