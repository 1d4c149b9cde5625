"""``slipfit report DIR``: figures and a Markdown (optionally HTML) report of a store of fits.

The store DIR (written by the batch layer) holds

- ``DIR/config.json``: the batch configuration;
- ``DIR/fits/<subject_id>__<model>.json``: one fit each, ``FitResult.to_dict()`` plus
  ``"subject"`` (``Subject.to_dict()``) and ``"model_variant"``;
- ``DIR/results.csv``: one row per subject x model (``subject_id``, ``model``, ``status``,
  ``reason``, ..., ``err.<output>.<leg>``);
- ``DIR/summary.json`` (optional): the batch summary, with the thesis' values.

The report is built from these files only: every solved fit's gait is re-simulated with
:func:`slipfit.models.simulate.simulate` from the stored model, parameters and apex state (the
GRF and COP curves drawn are that re-simulation), and checked against the stored events.

Output: ``DIR/report.md`` (and ``DIR/report.html`` with ``html=True``) linking PNGs in
``DIR/figures/``: per subject ``grf_<id>.png`` (model vs data per leg, vertical and fore-aft, on
normalised stance time, adjusted R^2 in the legend), ``cop_<id>.png`` (COP position, speed and
acceleration over stance, thesis Fig. 3.8/4.9) and ``errors_<id>.png`` (|error| per target and
model, 10 % line); ``errors_heatmap[_<legs>].png`` (every fit x target, one per leg set);
``solution_map.png`` (+ ``.csv``)
over k~ and the touchdown angle of one fitted model (thesis Fig. 3.9,
:mod:`slipfit.ocp.solution_map`, :mod:`.maps`).
The figures directory is regenerated: PNGs of these names that this run did not write are
removed, so the report never links a stale figure.

Python: :func:`build_report` (tables: :mod:`.tables`, writing: :mod:`.render`, figures:
:mod:`.plots`); CLI: ``slipfit report DIR [--no-map] [--subjects ...] [--map-grid N]
[--map-fit ID[__MODEL]] [--map-budget S] [--html]`` (:mod:`slipfit.commands.report`).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from slipfit.models.plausibility import warning_text
from slipfit.models.status import Status

from ..cohort.cv import CV_TARGETS, is_cv_variant, json_safe, read_cv_summaries
from ..cohort.store import StoredFit, StoreError, load_store, read_json_object, safe_name
from ..fitting.metrics import GOOD_ERROR_PCT, median_and_share
from .estimation import estimation_blocks
from .intervals import interval_blocks, interval_rows
from .render import Block, render_html, render_markdown
from .tables import (cv_lead_table, dof_table, error_summary, error_table, event_mismatch, flatten,
                     model_curves, thesis_subject_sum)

FIGURES_DIR = "figures"
_FIGURE_PATTERNS = ("grf_*.png", "cop_*.png", "errors_*.png", "solution_map*.png")
MAP_BUDGET_S = 40.0
"""Default wall-time budget of the report's solution map (s): symmetric gaits solve a 6 x 6
grid in ~5-20 s, asymmetric moving-COP gaits take seconds per point."""


@dataclass
class SubjectFigures:
    """The figures of one subject (paths relative to DIR; None where not drawn)."""

    grf: str | None = None
    cop: str | None = None
    errors: str | None = None
    models: set = field(default_factory=set)
    """Models drawn in the GRF/COP figures (solved fits that re-simulate)."""


def _subject_figures(sid: str, fits: Sequence[StoredFit], table: pd.DataFrame, fig_dir: Path,
                     rel: str) -> SubjectFigures:
    from .plots import plot_subject_cop, plot_subject_errors, plot_subject_grf  # matplotlib on use

    out = SubjectFigures()
    curves, r2 = {}, {}
    subject = scale = None
    legs: Sequence[str] | None = None
    for f in fits:
        g = f.gait()
        if g is None:
            continue
        curves[f.model] = model_curves(g)
        out.models.add(f.model)
        r2[f.model] = (f.data or {}).get("r2") or {}
        legs = legs or list(g.config.legs)
        subject = subject or f.subject()
    if curves:
        data = subject.nondimensional_grf() if subject is not None else {}
        scale = subject.scale if subject is not None else None
        who = f"subject {sid}" + (f" ({subject.mass_kg:g} kg, leg {subject.leg_length_m:g} m)"
                                  if subject is not None else "")
        name = f"grf_{safe_name(sid)}.png"
        plot_subject_grf(curves, legs, data, r2, fig_dir / name,
                         title=f"{who}: GRF, re-simulated fitted model vs data" if data else
                         f"{who}: GRF of the re-simulated fitted model only (the subject has no "
                         f"measured GRF)")
        out.grf = f"{rel}/{name}"
        name = f"cop_{safe_name(sid)}.png"
        plot_subject_cop(curves, legs, scale, fig_dir / name,
                         title=f"{who}: model COP over stance")
        out.cop = f"{rel}/{name}"
    sub = table.loc[[f.label for f in fits]].dropna(axis=1, how="all")
    if sub.size and np.isfinite(sub.to_numpy(dtype=float)).any():
        sub.index = [f.model for f in fits]
        name = f"errors_{safe_name(sid)}.png"
        plot_subject_errors(sub, fig_dir / name, title=f"subject {sid}: |relative error| per target")
        out.errors = f"{rel}/{name}"
    return out


def _heatmaps(fits: Sequence[StoredFit], table: pd.DataFrame, fig_dir: Path,
              rel: str) -> dict[tuple[str, ...], str]:
    """One error heatmap per leg set (``errors_heatmap.png``, or ``errors_heatmap_<legs>.png``
    when the store mixes leg names); returns {legs: relative path}."""
    from .plots import plot_error_heatmap

    groups = _by_legs(fits)
    out = {}
    for legs, group in groups.items():
        t = table.loc[[f.label for f in group]].dropna(axis=1, how="all")
        if not t.size or not np.isfinite(t.to_numpy(dtype=float)).any():
            continue
        name = "errors_heatmap.png" if len(groups) == 1 else f"errors_heatmap_{safe_name('-'.join(legs))}.png"
        plot_error_heatmap(t, fig_dir / name, title=f"|relative error| per fit and target, legs "
                           f"{', '.join(legs)} (line on the colour bar: {GOOD_ERROR_PCT:g} %)")
        out[legs] = f"{rel}/{name}"
    return out


def _choose_map_fit(fits: Sequence[StoredFit], which: str | None) -> StoredFit | None:
    ok = [f for f in fits if f.solved]
    if which:
        sid, _, model = which.partition("__")
        ok = [f for f in ok if f.subject_id == sid and (not model or f.model == model)]
        if not ok:
            raise StoreError(f"--map-fit {which!r}: no solved fit of that subject/model in the store")
    return ok[0] if ok else None


def _map_figure(f: StoredFit, fig_dir: Path, rel: str, grid: int,
                output: str | Sequence[str] | None, budget_s: float | None
                ) -> tuple[str | None, str | None, str]:
    """Solution map around fit ``f``; returns (png, csv, text) (paths None if it failed)."""
    from slipfit.ocp.solution_map import SKIPPED, default_axes

    from .maps import case_from_fit, subject_solution_map
    from .plots import plot_solution_map

    subject = f.subject()
    if output is None:
        output = ("speed", "error") if subject is not None and subject.targets else ("speed",)
    opts = ((f.data.get("config") or {}).get("solve_options")) or None
    try:
        case = case_from_fit(f.data)
        x, y = default_axes(case, grid)
        df = subject_solution_map(case, x, y, output, subject=subject, options=opts,
                                  time_budget_s=budget_s)
    except (ValueError, RuntimeError) as exc:  # a bad stored fit must not sink the report
        return None, None, f"Solution map of {f.label} not drawn: {exc}"
    png = fig_dir / "solution_map.png"
    plot_solution_map(df, png, title=f"{f.label}")
    csv = fig_dir / "solution_map.csv"
    df.assign(params=df["params"].map(json.dumps)).to_csv(csv, index=False)
    n_ok = int(df["solved"].sum())
    n_skip = int((df["status"] == SKIPPED).sum())
    skipped = (f", {n_skip} not attempted within the time budget of {budget_s:g} s"
               if n_skip else "")
    text = (f"Periodic gaits of the fitted {f.model} model of subject {f.subject_id} over "
            f"{x[0]} x {y[0]} ({len(x[1])} x {len(y[1])} grid, {n_ok}/{len(df)} solved and "
            f"verified by re-simulation{skipped}; warm-started outward from the fit; "
            f"{df.attrs['gait_quantity']} "
            f"{'free, kept closest to' if df.attrs.get('gait_free') else 'fixed at'} the "
            f"fitted value; {df.attrs['wall_s']:.1f} s). Colours: "
            f"{', '.join(df.attrs['outputs'])}; crosses: no periodic gait found; star: the fit. "
            f"Data: [{rel}/solution_map.csv]({rel}/solution_map.csv).")
    return f"{rel}/solution_map.png", f"{rel}/solution_map.csv", text


def _clean_figures(fig_dir: Path, keep: set[str]) -> None:
    for pattern in _FIGURE_PATTERNS + ("solution_map.csv",):
        for p in fig_dir.glob(pattern):
            if p.name not in keep:
                p.unlink()


# ---------------------------------------------------------------------- report
@dataclass
class Report:
    """What :func:`build_report` wrote."""

    markdown: Path
    html: Path | None
    figures: list[Path]
    fits: list[StoredFit]
    solution_map: Path | None
    wall_s: float
    notes: list[str] = field(default_factory=list)


def _read_json_optional(path: Path) -> tuple[Any, str | None]:
    return read_json_object(path) if path.is_file() else (None, None)


def _fit_row(f: StoredFit, table: pd.DataFrame, figs: SubjectFigures | None,
             summary: Mapping[str, Any] | None = None) -> dict[str, Any]:
    e = table.loc[f.label].to_numpy(dtype=float) if f.label in table.index else np.array([])
    med, share, n = median_and_share(e)
    d = f.data or {}
    r2 = d.get("r2") or {}
    g = f.gait() if f.solved else None
    mism = event_mismatch(d, g) if g is not None else math.nan
    drawn = figs is not None and f.model in figs.models
    links = [f"[{k}]({v})" for k, v, ok in (("GRF", figs.grf if figs else None, drawn),
                                             ("COP", figs.cop if figs else None, drawn),
                                             ("errors", figs.errors if figs else None,
                                              math.isfinite(med))) if v and ok]
    reason = f.reason + ("; " if f.reason and f.notes else "") + "; ".join(f.notes)
    return {"subject": f.subject_id, "model": f.model, "status": f.status,
            "reason": reason if len(reason) <= 160 else reason[:157] + "...",
            "median |err| %": med, "share < 10 %": share,
            "Err_sim sum %": ((d.get("err_sim") or {}).get("sum_pct")),
            "thesis Err_sim sum %": thesis_subject_sum(summary, f.model, f.subject_id),
            "R2 fy": "; ".join(f"{leg} {v['fy']:.3f}" for leg, v in r2.items()
                               if isinstance(v, Mapping) and isinstance(v.get("fy"), (int, float))),
            "re-sim events diff": mism,
            "quality warnings": ", ".join(w["code"] for w in f.quality_warnings()),
            "figures": " ".join(links)}


def _summary_block(summary: pd.DataFrame) -> pd.DataFrame:
    cols = {"model": "model", "fits": "fits", "solved": "solved", "errors": "errors",
            "median_pct": "median |err| % (all targets)", "share_below_10": "share < 10 %",
            "errsim_errors": "Err_sim errors", "errsim_median_pct": "Err_sim median %",
            "errsim_share_below_10": "Err_sim share < 10 %",
            "thesis_median_pct": "thesis Err_sim median %",
            "thesis_share_below_10": "thesis Err_sim share < 10 %",
            "thesis_same_median_pct": "thesis median %, same subjects",
            "thesis_same_share_below_10": "thesis share < 10 %, same subjects",
            "thesis_table": "thesis table"}
    return summary[[c for c in cols if c in summary]].rename(columns=cols)


def build_report(directory: str | Path, *, solution_map: bool = True,
                 subjects: Sequence[str] | None = None, map_grid: int = 6,
                 map_fit: str | None = None, map_output: str | Sequence[str] | None = None,
                 map_budget_s: float | None = MAP_BUDGET_S, html: bool = False) -> Report:
    """Write ``DIR/report.md`` (and ``report.html``) and its figures in ``DIR/figures``.

    Parameters
    ----------
    directory : str or Path
        The store DIR (see the module docstring).
    solution_map : bool
        Draw the solution map (``map_grid`` x ``map_grid`` periodic-gait solves, each a fraction
        of a second warm-started).
    subjects : sequence of str, optional
        Report only these subject ids.
    map_grid : int
        Points per axis of the solution map (default 6).
    map_fit : str, optional
        ``"SUBJECT"`` or ``"SUBJECT__MODEL"``: the fit the map is drawn around (default: the
        first solved fit).
    map_output : str or sequence, optional
        Map colours (default: walking speed and, with targets, the mean fit error).
    map_budget_s : float or None
        Wall-time budget of the map's solves in s (default :data:`MAP_BUDGET_S`; None: no
        limit); points not reached are drawn as not attempted.
    html : bool
        Also write ``DIR/report.html``.

    Raises
    ------
    StoreError
        DIR is missing, has no fits, or lacks a requested subject / map fit.
    """
    t0 = time.perf_counter()
    d = Path(directory)
    fits = load_store(d, subjects)
    # cross-validation fits are summarised by the lead table (cv_summary.json), not drawn
    cv_fits = [f for f in fits if is_cv_variant(f.model)]
    fits = [f for f in fits if not is_cv_variant(f.model)] or fits
    cvs = read_cv_summaries(d)
    if map_grid < 1:
        raise StoreError(f"map_grid = {map_grid} must be >= 1")
    fig_dir = d / FIGURES_DIR
    fig_dir.mkdir(exist_ok=True)
    config, cerr = _read_json_optional(d / "config.json")
    summary, serr = _read_json_optional(d / "summary.json")
    notes = [e for e in (cerr, serr) if e]
    table = error_table(fits)

    by_subject: dict[str, list[StoredFit]] = {}
    for f in fits:
        by_subject.setdefault(f.subject_id, []).append(f)
    figs = {sid: _subject_figures(sid, fs, table, fig_dir, FIGURES_DIR) for sid, fs in by_subject.items()}
    written = [p for s in figs.values() for p in (s.grf, s.cop, s.errors) if p]
    heat = _heatmaps(fits, table, fig_dir, FIGURES_DIR)
    written += list(heat.values())
    map_png = map_text = None
    map_csv = None
    if solution_map:
        mf = _choose_map_fit(fits, map_fit)
        if mf is None:
            map_text = "Solution map not drawn: no solved fit in the store."
        else:
            map_png, map_csv, map_text = _map_figure(mf, fig_dir, FIGURES_DIR, map_grid,
                                                     map_output, map_budget_s)
            if map_png:
                written.append(map_png)
    keep = {Path(p).name for p in written} | ({Path(map_csv).name} if map_csv else set())
    _clean_figures(fig_dir, keep)

    lead = _lead_blocks(d, fits, cvs, len(cv_fits))
    blocks = [("h1", f"slipfit report: {d.name}")] + lead + _blocks(
        d, fits, table, figs, heat, map_png, map_text, solution_map, config, summary, notes, subjects)[1:]
    md = d / "report.md"
    md.write_text(render_markdown(blocks), encoding="utf-8")
    html_path = None
    if html:
        html_path = d / "report.html"
        html_path.write_text(render_html(blocks, f"slipfit report: {d.name}"), encoding="utf-8")
    return Report(md, html_path, [d / p for p in written], fits, d / map_png if map_png else None,
                  time.perf_counter() - t0, notes)


REPORT_SUMMARY = ("report_summary.json", "report_summary.csv")
"""The report's own summary files: the lead table (and the fits' degrees of freedom)."""


def _lead_blocks(d: Path, fits: Sequence[StoredFit], cvs: Sequence[Mapping[str, Any]],
                 n_cv_fits: int) -> list[Block]:
    """The first page: the predictive (CV) error beside the fitted error, the no-model baseline
    and the thesis' Table 4.5/4.6 (one table per cross-validation scheme run on the store), and
    each fit's free quantities vs independent data; or that no cross-validation was run.  Also
    written to ``DIR/report_summary.json`` / ``.csv``."""
    loto = next((c for c in cvs if c.get("mode") == CV_TARGETS), None)
    dof = dof_table(fits, loto)
    b: list[Block] = [("h2", "Predictive vs fitted error")]
    leads = []
    if not cvs:
        b.append(("p", "No cross-validation was run on this store (`slipfit cohort ... --cv "
                       "leave-one-target-out`, or `--cv leave-one-trial-out` for participants with "
                       "several trials): every error in this report is a FITTED error (the model "
                       "matched the data it was given), not a prediction."))
    for cv in cvs:
        lead = cv_lead_table(cv)
        leads.append(lead)
        if cv.get("mode") == CV_TARGETS:
            what = (f"Cross-validation ({cv.get('mode')}, {n_cv_fits} CV fits and predictions in "
                    "the store): each target value was left out in turn (absent from the objective "
                    "and every constraint), the subject refitted, and the value predicted by the "
                    "fitted gait. Rows per held-out value: `cv.csv`.")
        else:
            alone = (cv.get("not_cross_validated") or {}).get("subjects") or []
            what = (f"Cross-validation ({cv.get('mode')}): each trial of a participant "
                    f"({len(cv.get('participants') or [])} participants, {len(cv.get('pairs') or [])} "
                    "ordered pairs of trials) predicted at its measured walking speed from the fit "
                    "of another trial of the same participant (the fitted legs and COP law kept), "
                    f"against copying the other trial's values. {len(alone)} subject(s) without "
                    "another trial are not cross-validated. Rows per predicted value: `cv_trials.csv`.")
        b.append(("p", what + " |relative error| %; a prediction not solved is a miss (error inf, "
                       "never below 10 %). The thesis' numbers are FITTED errors (Err_sim), not "
                       "predictions."))
        b.append(("table", lead))
    lead_all = pd.concat(leads, ignore_index=True) if leads else None
    b.append(("p", "Degrees of freedom of each fit: free quantities, those the periodicity fixes, "
                   "effective unknowns and independent data (the fit's `dof` record)."))
    b.append(("table", dof))
    out = {"cross_validation": [c.get("mode") for c in cvs] or None,
           "lead_table": None if lead_all is None else json_safe(lead_all.to_dict(orient="records")),
           "dof": json_safe(dof.to_dict(orient="records")),
           "ratio_intervals": json_safe(interval_rows(fits)[1].to_dict(orient="records"))}
    (d / REPORT_SUMMARY[0]).write_text(json.dumps(out, indent=2), encoding="utf-8")
    (lead_all if lead_all is not None else pd.DataFrame(
        [{"error": "no cross-validation was run", "median_pct": None}])).to_csv(d / REPORT_SUMMARY[1], index=False)
    return b


def _failure_text(f: StoredFit) -> str:
    """Status, reason, the fit's full message where the reason does not contain it, notes."""
    text = f"{f.label}: {f.status}: {f.reason or 'no reason given'}"
    msg = f.message
    if msg and msg not in f.reason:
        text += f" (fit message: {msg})"
    if f.notes:
        text += f" ({'; '.join(f.notes)})"
    return text


def _quality_blocks(fits: Sequence[StoredFit], n_ok: int) -> list[Block]:
    """The first page's list of every solved fit with a quality warning, and why."""
    warned = [(f, f.quality_warnings()) for f in fits if f.solved]
    warned = [(f, w) for f, w in warned if w]
    b: list[Block] = [("h2", "Quality warnings")]
    if not warned:
        b.append(("p", f"None of the {n_ok} solved fits has a quality warning."))
        return b
    b.append(("p", f"{len(warned)} of {n_ok} solved fits have quality warnings: each gait was "
                   "re-simulated and verified (status solved), but it misses its data or walks as "
                   "no person does (slipfit.fits.fitting.quality; ranges in "
                   "slipfit.models.plausibility)."))
    b.append(("ul", [f"{f.label}: {warning_text(w)}" for f, w in warned]))
    return b


def _input_blocks(fits: Sequence[StoredFit]) -> list[Block]:
    """The first page's list of the fits whose subject data carry input warnings (the data as
    given: e.g. a walking speed its own stride length / stride time contradicts), or nothing."""
    warned = [(f, f.input_warnings()) for f in fits]
    warned = [(f, w) for f, w in warned if w]
    if not warned:
        return []
    return [("h2", "Input warnings"),
            ("p", f"{len(warned)} of {len(fits)} fits have subjects whose data are unusual or "
                  "contradict each other (slipfit.models.plausibility): no gait can match such "
                  "data everywhere, so their errors and held-out predictions carry it."),
            ("ul", [f"{f.label}: {warning_text(w)}" for f, w in warned])]


def _by_legs(fits: Sequence[StoredFit]) -> dict[tuple[str, ...], list[StoredFit]]:
    """Fits grouped by their subject's legs (e.g. R/L and MP/LP error tables apart)."""
    out: dict[tuple[str, ...], list[StoredFit]] = {}
    for f in fits:
        legs = tuple(((f.data or {}).get("subject") or {}).get("legs") or ())
        out.setdefault(legs or ("?",), []).append(f)
    return out


def _blocks(d: Path, fits: list[StoredFit], table: pd.DataFrame, figs: dict[str, SubjectFigures],
            heat: dict[tuple[str, ...], str], map_png: str | None, map_text: str | None, want_map: bool,
            config: Any, summary: Any, notes: list[str], subjects: Sequence[str] | None) -> list[Block]:
    n_ok = sum(f.status == Status.SOLVED for f in fits)
    failed = [f for f in fits if f.status != Status.SOLVED]
    b: list[Block] = [("h1", f"slipfit report: {d.name}")]
    b.append(("p", f"Store `{d}`: {len(fits)} fits ({n_ok} solved, {len(failed)} not solved) of "
                   f"{len({f.subject_id for f in fits})} subjects, models "
                   f"{', '.join(sorted({f.model for f in fits}))}"
                   + (f"; subjects selected: {', '.join(subjects)}" if subjects else "") + ". "
                   "Figures show each fitted model re-simulated from its stored parameters and apex "
                   "state; 're-sim events diff' is the largest difference of the stored event times "
                   "and COP positions from that re-simulation (non-dimensional)."))
    if notes:
        b.append(("ul", notes))
    b += _quality_blocks(fits, n_ok)
    b += _input_blocks(fits)
    b.append(("h2", "Fits"))
    rows = pd.DataFrame([_fit_row(f, table, figs.get(f.subject_id), summary) for f in fits])
    if rows["thesis Err_sim sum %"].isna().all():
        rows = rows.drop(columns="thesis Err_sim sum %")
    b.append(("table", rows))
    if failed:
        b.append(("h3", "Fits not solved"))
        b.append(("ul", [_failure_text(f) for f in failed]))
    b.append(("h2", "Errors"))
    b.append(("p", f"Errors are |relative errors| = |100 (model - data) / data| of each target (SI), "
                   f"median and share below {GOOD_ERROR_PCT:g} % over the solved fits of each model; "
                   "Err_sim: the thesis' six spatio-temporal errors (step length, single and double "
                   "support per leg) from one solution per subject (sec. 4.3.1)."
                   + (" Thesis values from `summary.json`." if summary else "")))
    b.append(("table", _summary_block(error_summary(fits, summary, table))))
    for legs, group in _by_legs(fits).items():
        t = table.loc[[f.label for f in group]].dropna(axis=1, how="all")
        if t.shape[1]:
            b.append(("p", f"Absolute relative error (%) per target, legs {', '.join(legs)}:"))
            t.insert(0, "fit", t.index)
            b.append(("table", t.reset_index(drop=True)))
            if legs in heat:
                b.append(("img", (f"absolute relative error per fit and target, legs "
                                  f"{', '.join(legs)}", heat[legs])))
    b += estimation_blocks(fits)
    b += interval_blocks(fits)
    b.append(("h2", "Figures per subject"))
    for sid, s in figs.items():
        b.append(("h3", f"Subject {sid}"))
        if not (s.grf or s.cop or s.errors):
            b.append(("p", "No solved fit to draw."))
        for alt, p in (("GRF: model vs data", s.grf), ("COP over stance", s.cop),
                       ("errors per target", s.errors)):
            if p:
                b.append(("img", (f"{sid}: {alt}", p)))
    b.append(("h2", "Solution map"))
    if not want_map:
        b.append(("p", "Skipped (--no-map)."))
    else:
        b.append(("p", map_text or ""))
        if map_png:
            b.append(("img", ("solution map", map_png)))
    if summary is not None:
        b.append(("h2", "Batch summary (summary.json)"))
        if (d / "summary.md").is_file():
            b.append(("p", "The batch layer's own summary: [summary.md](summary.md)."))
        flat = {k: v for k, v in flatten(summary).items() if "per_subject" not in k}
        b.append(("table", pd.DataFrame({"key": list(flat), "value": [
            v if isinstance(v, (int, float, str, type(None))) else json.dumps(v)
            for v in flat.values()]})))
    if config is not None:
        b.append(("h2", "Batch configuration (config.json)"))
        b.append(("code", json.dumps(config, indent=2)))
    return b
