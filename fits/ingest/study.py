"""A lab folder of subjects, conditions and trials -> one subject per trial, a tidy table and
one mean +- SD subject per condition (``slipfit ingest-dir DIR --subjects META.csv --out STUDY``).

Trials
    Every force file under DIR whose path (relative to DIR, with ``/``) matches the trial
    ``pattern``, a regular expression with the named groups ``subject``, ``condition`` and
    ``trial``.  The built-in :data:`SCHREIBER_PATTERN` reads the Schreiber & Moissenet layout
    ``SUBJECT/dynamic/SUBJECT_C4_05_grf.mot`` (and ``SUBJECT/SUBJECT_C4_05_grf.mot``).  A trial's
    companion files share its base name: ``BASE_grf.xml`` or ``BASE.xml`` (ExternalLoads) and
    ``BASE.trc`` (markers).  When a trial has both a .mot and a .c3d, ``prefer`` picks one.
META.csv
    One row per subject: an id column (``subject``, ``subjectID``, ``id``), the mass (``mass``,
    ``mass_kg``) and optionally the height (``height``, ``height_m``) and the SLIP leg length
    (``leg_length_m``); names are matched case-insensitively.  (Segment leg lengths such as the
    dataset's ``rightLegLength`` are NOT the SLIP's hip-to-COP l0 and are kept in the provenance
    only.)
Output (STUDY/)
    ``subjects/<subject>_<condition>_<trial>.json`` (one SUBJECT per trial, as ``slipfit ingest``
    writes it), ``trials.csv`` (the tidy table: one row per good trial with ``subject``,
    ``condition``, ``trial``, the subject columns of :meth:`Subject.to_row` and ``source.<target>``
    naming where each target came from; ``slipfit cohort STUDY/trials.csv`` takes it),
    ``conditions/<subject>_<condition>.json`` and ``conditions.csv`` (the trials of one
    subject and condition combined: mean targets, their SD across trials as ``spread``, mean GRF
    curves), ``bad_trials.csv`` (file and reason of every trial that could not be ingested; the
    others go on) and ``plots/`` with ``plot=True``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from slipfit.models.jsonio import jsonable, write_json
from slipfit.ocp.pool import default_workers, process_map


#: Built-in trial pattern: the Schreiber & Moissenet (2019) layout.
SCHREIBER_PATTERN = (r"^(?:.*/)?(?P<subject>[^/_]+)_(?P<condition>[^/_]+)_(?P<trial>[^/_]+?)"
                     r"(?:_grf)?\.(?:mot|c3d)$")
_META_COLUMNS = {"id": ("subject", "subjectid", "subject_id", "id"),
                 "mass_kg": ("mass_kg", "mass"), "height_m": ("height_m", "height"),
                 "leg_length_m": ("leg_length_m",)}


@dataclass
class Trial:
    subject: str
    condition: str
    trial: str
    files: list[Path]

    @property
    def id(self) -> str:
        return f"{self.subject}_{self.condition}_{self.trial}"


@dataclass
class StudyResult:
    """What :func:`ingest_dir` did: the tidy table, the per-condition table, the bad trials."""

    out: Path
    table: pd.DataFrame
    conditions: pd.DataFrame
    bad: pd.DataFrame
    subjects: dict[str, dict] = field(default_factory=dict)


def read_meta(path) -> dict[str, dict[str, Any]]:
    """Subject id -> {"mass_kg", "height_m"?, "leg_length_m"?, "extra": {other columns}}."""
    path = Path(path)
    try:
        df = pd.read_csv(path, dtype=str)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the subjects table: {exc}") from None
    lower = {c.lower().strip(): c for c in df.columns}
    col = {}
    for key, names in _META_COLUMNS.items():
        hit = next((lower[n] for n in names if n in lower), None)
        if hit is not None:
            col[key] = hit
    for need in ("id", "mass_kg"):
        if need not in col:
            raise ValueError(f"{path}: no {need.replace('_kg', '')} column (one of "
                             f"{list(_META_COLUMNS[need])}); columns: {list(df.columns)}")
    out = {}
    for i, row in df.iterrows():
        sid = str(row[col["id"]]).strip()
        rec: dict[str, Any] = {"extra": {}}
        for key in ("mass_kg", "height_m", "leg_length_m"):
            if key in col and isinstance(row[col[key]], str) and row[col[key]].strip():
                try:
                    v = float(row[col[key]])
                except ValueError:
                    raise ValueError(f"{path}: row {i + 2} (subject {sid!r}), column "
                                     f"{col[key]!r}: {row[col[key]]!r} is not a number") from None
                if not (math.isfinite(v) and v > 0):
                    raise ValueError(f"{path}: row {i + 2} (subject {sid!r}), column "
                                     f"{col[key]!r}: {v!r} must be a positive number")
                rec[key] = v
        if "mass_kg" not in rec:
            raise ValueError(f"{path}: row {i + 2} (subject {sid!r}) has no mass")
        rec["extra"] = {c: row[c] for c in df.columns if c not in col.values()}
        if sid in out:
            raise ValueError(f"{path}: subject {sid!r} appears twice")
        out[sid] = rec
    return out


def find_trials(folder, pattern: str = SCHREIBER_PATTERN, prefer: str = "mot") -> list[Trial]:
    """The trials under ``folder`` (see the module docstring), sorted by id."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder")
    try:
        rx = re.compile(pattern)
    except re.error as exc:
        raise ValueError(f"pattern {pattern!r}: not a regular expression ({exc})") from None
    missing = {"subject", "condition", "trial"} - set(rx.groupindex)
    if missing:
        raise ValueError(f"pattern {pattern!r} lacks the named group(s) {sorted(missing)} "
                         "(write them as (?P<subject>...), (?P<condition>...), (?P<trial>...))")
    if prefer not in ("mot", "c3d"):
        raise ValueError(f"prefer must be 'mot' or 'c3d', got {prefer!r}")
    found: dict[tuple[str, str, str], dict[str, Path]] = {}
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or p.suffix.lower() not in (".mot", ".sto", ".c3d"):
            continue
        m = rx.match(p.relative_to(folder).as_posix())
        if not m:
            continue
        key = (m["subject"], m["condition"], m["trial"])
        kind = "c3d" if p.suffix.lower() == ".c3d" else "mot"
        found.setdefault(key, {})[kind] = p
    trials = []
    for (s, c, t), kinds in sorted(found.items()):
        f = kinds.get(prefer) or next(iter(kinds.values()))
        base = f.with_suffix("")
        base = base.with_name(base.name[:-4]) if base.name.endswith("_grf") else base
        files = [f]
        if f.suffix.lower() != ".c3d":
            for xml in (Path(f"{base}_grf.xml"), Path(f"{base}.xml")):
                if xml.exists():
                    files.append(xml)
                    break
        trc = Path(f"{base}.trc")
        if trc.exists():
            files.append(trc)
        trials.append(Trial(s, c, t, files))
    if not trials:
        raise ValueError(f"{folder}: no force file (.mot, .sto, .c3d) matches the trial pattern "
                         f"{pattern!r}")
    return trials


def _ingest_one(trial: Trial, meta: Mapping[str, Any], options: Mapping[str, Any],
                plot_dir: str | None) -> tuple[str, dict | None, str | None]:
    """Worker: (trial id, subject dict or None, error line or None); never raises for bad input."""
    import warnings

    from .pipeline import ingest
    from .plot import plot_trial
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            subject, analyses = ingest(trial.files, meta["mass_kg"], height_m=meta.get("height_m"),
                                       leg_length_m=meta.get("leg_length_m"),
                                       subject_id=trial.id, return_analyses=True, **options)
        if plot_dir is not None:
            plot_trial(analyses, Path(plot_dir) / f"{trial.id}.png", title=trial.id)
        return trial.id, subject, None
    except ValueError as exc:  # IngestError and other bad-input errors: one line
        return trial.id, None, " ".join(str(exc).split())


def _ingest_item(item: tuple) -> tuple[str, dict | None, str | None]:
    """:func:`_ingest_one` of one ``(trial, meta, options, plot_dir)`` tuple (for the pool)."""
    return _ingest_one(*item)


def _row(subject: Mapping[str, Any], trial: Trial | None, condition_of: tuple[str, str] | None = None):
    from ..subjects.subject import Subject
    row = Subject.from_dict({k: v for k, v in subject.items() if k != "provenance"}).to_row()
    row = row.drop(labels=[c for c in ("spread",) if c in row.index])
    head = {}
    if trial is not None:
        head = {"subject": trial.subject, "condition": trial.condition, "trial": trial.trial}
    elif condition_of is not None:
        head = {"subject": condition_of[0], "condition": condition_of[1],
                "trial": f"mean of {subject['provenance'].get('n_trials')}"}
    srcs = (subject.get("provenance") or {}).get("sources") or {}
    src_cols = {}
    for name, v in srcs.items():
        if isinstance(v, dict):
            for leg, s in v.items():
                src_cols[f"source.{name}.{leg}"] = s
        elif v is not None:
            src_cols[f"source.{name}"] = v
    return pd.concat([pd.Series(head, dtype=object), row, pd.Series(src_cols, dtype=object)])


def combine_trials(subjects: Sequence[Mapping[str, Any]], subject_id: str) -> dict:
    """The trials of one subject and condition as ONE subject: each target the mean over the
    trials that have it, its SD across trials as ``spread`` (two or more trials), the mean of the
    trials' mean GRF curves on normalised stance time (``fy_sd``/``fx_sd`` across trials), the
    mean mass and leg length, and the trials' provenance."""
    if not subjects:
        raise ValueError(f"{subject_id}: no trial to combine")
    legs = list(subjects[0]["legs"])
    targets, spread = {}, {}
    names = sorted({n for s in subjects for n in s["targets"]})
    for name in names:
        vals = [s["targets"][name] for s in subjects if name in s["targets"]]
        if isinstance(vals[0], dict):
            per = {}
            for leg in legs:
                v = [x[leg] for x in vals if leg in x]
                if v:
                    per[leg] = float(np.mean(v))
                    if len(v) > 1:
                        spread.setdefault(name, {})[leg] = float(np.std(v, ddof=1))
            if per:
                targets[name] = per
        else:
            targets[name] = float(np.mean(vals))
            if len(vals) > 1:
                spread[name] = float(np.std(vals, ddof=1))
    grf = {}
    for leg in legs:
        curves = [s["grf"][leg] for s in subjects if leg in (s.get("grf") or {})]
        if not curves:
            continue
        T = float(np.mean([c["t"][-1] for c in curves]))
        sg = np.linspace(0.0, 1.0, len(curves[0]["t"]))
        g: dict[str, Any] = {"t": (sg * T).tolist(), "unit": "N", "axis": "time",
                             "n_stances": int(sum(c.get("n_stances", 1) for c in curves))}
        for f in ("fx", "fy"):
            ys = [np.interp(sg, np.asarray(c["t"]) / c["t"][-1], c[f]) for c in curves]
            g[f] = np.mean(ys, 0).tolist()
            if len(ys) > 1:
                g[f"{f}_sd"] = np.std(ys, 0, ddof=1).tolist()
        grf[leg] = g
    speeds = [s["speed_mps"] for s in subjects if s.get("speed_mps") is not None]
    out: dict[str, Any] = {"id": subject_id,
                           "mass_kg": float(np.mean([s["mass_kg"] for s in subjects])),
                           "leg_length_m": float(np.mean([s["leg_length_m"] for s in subjects])),
                           "legs": legs, "targets": targets, "spread": spread}
    if speeds:
        out["speed_mps"] = float(np.mean(speeds))
    if grf:
        out["grf"] = grf
    sources: dict[str, Any] = {}
    for s in subjects:
        for name, v in ((s.get("provenance") or {}).get("sources") or {}).items():
            if isinstance(v, dict):
                for leg, src in v.items():
                    sources.setdefault(name, {}).setdefault(leg, set()).add(src)
            elif v is not None:
                sources.setdefault(name, set()).add(v)
    sources = {k: ({leg: " | ".join(sorted(x)) for leg, x in v.items()} if isinstance(v, dict)
                   else " | ".join(sorted(v))) for k, v in sources.items()}
    out["provenance"] = {"combined_from": [s["id"] for s in subjects], "n_trials": len(subjects),
                         "sources": sources,
                         "spread": "SD across the trials (ddof 1); the fit weighs each target by "
                                   "its relative spread (slipfit.fits.fitting.objective)",
                         "trials": [s.get("provenance") for s in subjects]}
    return jsonable(out)


def ingest_dir(folder, meta_csv, out, *, pattern: str = SCHREIBER_PATTERN, prefer: str = "mot",
               workers: int | None = None, progress: bool = True, plot: bool = False,
               options: Mapping[str, Any] | None = None) -> StudyResult:
    """Ingest every trial under ``folder`` into ``out`` (see the module docstring).

    ``workers``: processes (default: CPU count, at most the number of trials; 1: in-process).
    ``options``: keyword arguments of :func:`.pipeline.ingest` for every trial (threshold_n,
    belt_speed, plates, ...).  Bad trials are listed in ``bad_trials.csv``; ValueError when no
    trial could be ingested."""
    from tqdm.auto import tqdm

    out = Path(out)
    meta = read_meta(meta_csv)
    trials = find_trials(folder, pattern, prefer)
    out.mkdir(parents=True, exist_ok=True)
    for sub in ("subjects", "conditions") + (("plots",) if plot else ()):
        (out / sub).mkdir(exist_ok=True)
    plot_dir = str(out / "plots") if plot else None
    options = dict(options or {})
    results: dict[str, tuple[dict | None, str | None]] = {}
    todo = []
    for tr in trials:
        if tr.subject not in meta:
            results[tr.id] = (None, f"{tr.files[0]}: subject {tr.subject!r} has no row in {meta_csv}")
        else:
            todo.append(tr)
    n_workers = max(1, min(workers or default_workers(), len(todo) or 1))
    bar = tqdm(total=len(todo), desc="ingest", unit="trial", disable=not progress)
    if n_workers == 1:
        for tr in todo:
            tid, subj, err = _ingest_one(tr, meta[tr.subject], options, plot_dir)
            results[tid] = (subj, err)
            bar.update()
    else:
        items = [(tr, meta[tr.subject], options, plot_dir) for tr in todo]
        for k, res, exc in process_map(_ingest_item, items, n_workers):
            if exc is not None:  # the worker was lost or the result did not pickle
                tr = todo[k]
                res = (tr.id, None, f"{tr.files[0]}: {type(exc).__name__}: {exc}")
            tid, subj, err = res
            results[tid] = (subj, err)
            bar.update()
    bar.close()
    rows, bad, good = [], [], {}
    for tr in trials:
        subj, err = results[tr.id]
        if subj is None:
            bad.append({"subject": tr.subject, "condition": tr.condition, "trial": tr.trial,
                        "file": str(tr.files[0]), "reason": err})
            continue
        subj.setdefault("provenance", {})["study"] = {
            "subject": tr.subject, "condition": tr.condition, "trial": tr.trial,
            "meta": jsonable(meta[tr.subject]), "files": [str(f) for f in tr.files]}
        write_json(out / "subjects" / f"{tr.id}.json", subj)
        good[tr.id] = subj
        rows.append(_row(subj, tr))
    if not good:
        pd.DataFrame(bad).to_csv(out / "bad_trials.csv", index=False)
        raise ValueError(f"{folder}: no trial could be ingested ({len(bad)} bad; first: "
                         f"{bad[0]['reason'] if bad else 'none'})")
    table = pd.DataFrame(rows)
    table.to_csv(out / "trials.csv", index=False)
    crow = []
    by_cond: dict[tuple[str, str], list[dict]] = {}
    for tr in trials:
        if tr.id in good:
            by_cond.setdefault((tr.subject, tr.condition), []).append(good[tr.id])
    for (s, c), subs in sorted(by_cond.items()):
        comb = combine_trials(subs, f"{s}_{c}")
        write_json(out / "conditions" / f"{s}_{c}.json", comb)
        crow.append(_row(comb, None, (s, c)))
    conditions = pd.DataFrame(crow)
    conditions.to_csv(out / "conditions.csv", index=False)
    bad_df = pd.DataFrame(bad, columns=["subject", "condition", "trial", "file", "reason"])
    bad_df.to_csv(out / "bad_trials.csv", index=False)
    return StudyResult(out, table, conditions, bad_df, good)
