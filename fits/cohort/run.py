"""Fit a cohort: many subjects x model variants, each fit stored as it finishes.

- :func:`load_subjects`: the built-in ``stroke`` cohort (thesis Tables 4.1/4.2) or a CSV of
  subjects (the columns of :meth:`slipfit.fits.subjects.subject.Subject.to_row`).
- :func:`build_tasks`, :func:`run_cohort`: every (subject, variant) fit (options:
  :mod:`.variants`) on a local process pool or dask (:mod:`.batch`), stored in an output folder
  (:mod:`.store`) as each one finishes; a rerun skips the pairs already fitted with the same
  options; the summary beside the thesis at the end (:mod:`.summary`).
- :func:`stop_on_sigterm`: SIGTERM stops a batch after the fit in progress (``slipfit cohort``).

Units: subjects and targets in SI; fitted parameters non-dimensional (k~ = k l0/(m g), angles in
rad from the vertical, lengths per l0, speeds per sqrt(g l0)) with SI twins; errors in % (|.|).
"""
from __future__ import annotations

import contextlib
import copy
import math
import platform
import signal
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import pandas as pd

from slipfit.models.laws import FIT_DEFAULT_COP
from slipfit.models.status import Status

from ..subjects.subject import Subject
from .batch import FitTask, run_tasks
from .cv import CV_TARGETS, CV_TRIALS, check_cv_mode, cv_tasks, write_cv
from .cv_trials import predict_tasks, trial_pairs, write_cv_trials
from .store import CohortStore, fit_row, now_iso
from .summary import write_summary
from .variants import VARIANTS, resolve_variants, subject_options

BUILTIN_COHORTS = ("stroke",)
REQUIRED_COLUMNS = ("id", "mass_kg", "leg_length_m")

#: Set by SIGTERM (:func:`stop_on_sigterm`): the batch stops after the fit in progress (checked
#: when a fit is stored), even when CasADi swallowed the KeyboardInterrupt raised inside a solve.
STOP_REQUESTED = threading.Event()


def _sigterm(signum, frame):  # pragma: no cover - signal handler
    # once: a second SIGTERM then kills at once
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    STOP_REQUESTED.set()
    raise KeyboardInterrupt


@contextlib.contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """While inside: SIGTERM raises KeyboardInterrupt and sets :data:`STOP_REQUESTED` (a fit
    that finishes afterwards is not stored as final), a second SIGTERM kills at once; the
    previous handler is restored on exit."""
    STOP_REQUESTED.clear()
    previous = signal.signal(signal.SIGTERM, _sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# ---------------------------------------------------------------------- subjects
def _subjects_from_csv(path: Path) -> list[Subject]:
    try:
        df = pd.read_csv(path, dtype={"id": str})
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the subjects CSV: {exc}") from None
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: missing CSV column(s) {missing} (required: {list(REQUIRED_COLUMNS)})")
    if not any(str(c).startswith("target.") for c in df.columns):
        raise ValueError(f"{path}: no target column (target.<output>.<leg>, e.g. target.step_length.MP)")
    subjects = []
    for i, (_, row) in enumerate(df.iterrows()):
        try:
            subjects.append(Subject.from_row(row))
        except ValueError as exc:
            # row i + 1 of the data is line i + 2 of the file (line 1 is the header)
            raise ValueError(f"{path}: row {i + 1} (line {i + 2}, id {row.get('id')!r}): {exc}") from None
    return subjects


def _subjects_from_dir(path: Path) -> list[Subject]:
    """Every ``*.json`` SUBJECT in the folder (file name order; e.g. ``slipfit ingest-dir``'s
    ``subjects/``); ValueError naming the file that is not one."""
    files = sorted(path.glob("*.json"))
    if not files:
        raise ValueError(f"{path}: a cohort folder without subject JSON files (*.json)")
    subjects = []
    for f in files:
        try:
            subjects.append(Subject.from_json(f))
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"{f}: not a subject: {exc}") from None
    return subjects


def load_subjects(source: str | Path | Sequence[Subject | Mapping[str, Any]],
                  subject_ids: Sequence[str] | str | None = None) -> tuple[list[Subject], dict[str, Any]]:
    """Subjects of a cohort and a description of their source (for ``config.json``).

    Parameters
    ----------
    source : str, path or sequence
        ``"stroke"`` (the 15 stroke survivors of thesis Tables 4.1/4.2,
        :func:`slipfit.fits.subjects.datasets.stroke_cohort`), a folder of SUBJECT JSON files
        (``*.json``, e.g. ``slipfit ingest-dir``'s ``subjects/``), a CSV file with one subject per row
        (columns of :meth:`Subject.to_row`; ``id``, ``mass_kg``, ``leg_length_m`` and at least one
        ``target.*`` column required), or Subjects / subject dicts.
    subject_ids : list or "id1,id2", optional
        Keep these subjects only, in this order; ValueError naming an unknown id.
    """
    if isinstance(source, (str, Path)):
        name = str(source)
        if name in BUILTIN_COHORTS:
            from ..subjects.datasets import stroke_cohort

            subjects = stroke_cohort()
            desc: dict[str, Any] = {"kind": "builtin", "name": name,
                                    "what": "thesis Tables 4.1 and 4.2 (slipfit.fits.subjects.datasets.stroke_cohort)"}
        else:
            path = Path(name)
            if path.is_dir():
                subjects = _subjects_from_dir(path)
                desc = {"kind": "folder", "path": str(path.resolve())}
            elif not path.is_file():
                raise ValueError(f"cohort {name!r}: neither a built-in cohort {list(BUILTIN_COHORTS)} "
                                 "nor an existing CSV file or folder of subject JSON files")
            else:
                subjects = _subjects_from_csv(path)
                desc = {"kind": "csv", "path": str(path.resolve())}
    else:
        subjects = [s if isinstance(s, Subject) else Subject.from_dict(s) for s in source]
        desc = {"kind": "python", "n": len(subjects)}
    if not subjects:
        raise ValueError("the cohort has no subjects")
    ids = [s.id for s in subjects]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ValueError(f"subject id(s) {dup} appear more than once")
    if subject_ids is not None:
        want = [s.strip() for s in subject_ids.split(",")] if isinstance(subject_ids, str) else list(subject_ids)
        want = [w for w in want if w]
        unknown = [w for w in want if w not in ids]
        if unknown:
            raise ValueError(f"subjects: unknown subject id(s) {unknown}; known: {ids}")
        by_id = {s.id: s for s in subjects}
        subjects = [by_id[w] for w in want]
    desc["subjects"] = [s.id for s in subjects]
    return subjects, desc


# ---------------------------------------------------------------------- batch
@dataclass
class CohortRun:
    """What :func:`run_cohort` did.

    Attributes
    ----------
    store : CohortStore
    table : DataFrame
        ``results.csv`` rows of this batch's (subject, variant) pairs, in task order.
    docs : dict
        ``{(subject_id, variant): fit document}`` of this batch's pairs (stored or new).
    fitted, skipped : list of (subject_id, variant)
        Pairs fitted by this run, and pairs already stored with a final status.
    summary : dict or None
        :func:`cohort_summary` of the store (when written).
    cv_summary : dict or None
        :func:`slipfit.fits.cohort.cv.cv_summary` (with ``cv``).
    problems : dict
        Stored fit files that were unreadable or invalid (refitted): ``{file name: why}``.
    lock_note : str or None
        Set when a lock file left by a process that is gone was taken over.
    """

    store: CohortStore
    table: pd.DataFrame
    docs: dict[tuple[str, str], dict[str, Any]]
    fitted: list[tuple[str, str]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    summary: dict[str, Any] | None = None
    cv_summary: dict[str, Any] | None = None
    problems: dict[str, str] = field(default_factory=dict)
    lock_note: str | None = None

    @property
    def statuses(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for d in self.docs.values():
            out[d["status"]] = out.get(d["status"], 0) + 1
        return out

    @property
    def all_solved(self) -> bool:
        return all(d["status"] == Status.SOLVED for d in self.docs.values())


def build_tasks(subjects: Sequence[Subject], models: Sequence[str], *, starts: int = 8, seed: int = 0,
                timeout_s: float | None = None, identifiability: bool = True,
                solve_options: Mapping[str, Any] | None = None,
                variants: Mapping[str, Mapping[str, Any]] | None = None) -> list[FitTask]:
    """One validated :class:`FitTask` per (variant, subject), variant-major.  ValueError (naming
    the subject and variant) when a subject's options are invalid."""
    from ..fitting.options import resolve_config

    if timeout_s is not None and not (isinstance(timeout_s, (int, float)) and timeout_s > 0
                                      and math.isfinite(timeout_s)):
        raise ValueError(f"timeout = {timeout_s!r} must be a positive number of seconds")
    tasks = []
    for variant in models:
        for s in subjects:
            opts = subject_options(s, variant, starts=starts, seed=seed, identifiability=identifiability,
                                   solve_options=solve_options, variants=variants)
            try:
                resolve_config(s, opts)
            except ValueError as exc:
                raise ValueError(f"subject {s.id!r}, model {variant!r}: {exc}") from None
            tasks.append(FitTask(s.to_dict(), variant, opts, None if timeout_s is None else float(timeout_s)))
    return tasks


def _config(store: CohortStore, source: Mapping[str, Any], models: Sequence[str],
            table: Mapping[str, Mapping[str, Any]], batch: Mapping[str, Any]) -> dict[str, Any]:
    import casadi

    from slipfit import __version__

    old = store.read_config() or {}
    variants = dict(old.get("variants") or {})
    variants.update({m: copy.deepcopy(dict(table[m])) for m in models})
    return {"slipfit_version": __version__, "casadi_version": casadi.__version__,
            "python": platform.python_version(), "source": dict(source), "models": list(models),
            "variants": variants, "batch": dict(batch), "runs": list(old.get("runs") or []),
            "layout": {"fits": "fits/<subject_id>__<model>.json", "table": "results.csv",
                       "log": "log.jsonl", "summary": ["summary.json", "summary.md"]}}


def run_cohort(source: str | Path | Sequence[Subject | Mapping[str, Any]], out: str | Path,
               models: str | Sequence[str] = (FIT_DEFAULT_COP,), *, workers: int = 1, scheduler: Any = None,
               starts: int = 8, seed: int = 0, timeout_s: float | None = None,
               subject_ids: Sequence[str] | str | None = None, progress: bool = True,
               identifiability: bool = True, solve_options: Mapping[str, Any] | None = None,
               variants: Mapping[str, Mapping[str, Any]] | None = None,
               summary: bool = True, cv: str | None = None) -> CohortRun:
    """Fit every (subject, variant) pair of a cohort into the folder ``out``.

    Parameters
    ----------
    source : "stroke", CSV path, or Subjects
        See :func:`load_subjects`.
    out : path
        Output folder (``config.json``, ``fits/``, ``results.csv``, ``log.jsonl``, summaries).
    models : "omega2,omega1" or list
        Variant names (keys of ``variants``, default :data:`VARIANTS`).
    workers : int
        Local processes (1: in this process).  Results do not depend on it.
    scheduler : str, distributed.Client or cluster, optional
        Run on dask.distributed (``Client(scheduler)``) instead of local processes.
    starts, seed : int
        Multistart size per fit; batch seed (per subject: :func:`subject_seed`).
    timeout_s : float, optional
        Wall-time budget per fit, s (status "timeout" when exceeded).
    subject_ids : optional
        Only these subjects.
    progress : bool
        tqdm progress bar.
    identifiability, solve_options, variants
        See :func:`subject_options`.
    summary : bool
        Write ``summary.json`` and ``summary.md`` at the end.
    cv : "leave-one-target-out" or "leave-one-trial-out", optional
        Also run the cross-validation fits (:mod:`.cv`: one task per subject, variant and
        held-out target value, stored like any other fit) and write ``cv.csv`` and
        ``cv_summary.json``; or, after the fits, predict each trial of a participant from the
        fit of each of its other trials (:mod:`.cv_trials`, stored like fits) and write
        ``cv_trials.csv`` and ``cv_trials_summary.json`` (``CohortRun.cv_summary``).

    A pair whose JSON is stored with a final status (solved, failed) and the same fit options is
    skipped; timeouts, lost workers and everything else are (re)fitted.  Each finished fit is
    stored at once (JSON, log line, ``results.csv`` rewritten), so an interruption loses nothing
    finished.
    """
    table = VARIANTS if variants is None else variants
    names = resolve_variants(models, table)
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} must be an integer >= 1")
    check_cv_mode(cv)
    subjects, desc = load_subjects(source, subject_ids)
    tasks = build_tasks(subjects, names, starts=starts, seed=seed, timeout_s=timeout_s,
                        identifiability=identifiability, solve_options=solve_options, variants=table)
    extra = [] if cv != CV_TARGETS else cv_tasks(subjects, names, starts=starts, seed=seed,
                                                 timeout_s=timeout_s, solve_options=solve_options,
                                                 variants=table)
    tasks += extra
    store = CohortStore(out)
    batch = {"starts": starts, "seed": seed, "timeout_s": timeout_s, "identifiability": identifiability,
             "solve_options": dict(solve_options or {}), "cv": cv}
    with store.lock() as lock:  # one writer per folder (StoreLocked names the other one)
        config = _config(store, desc, names, table, batch)
        run = {"run": len(config["runs"]) + 1, "started": now_iso(), "finished": None,
               "workers": workers, "n_tasks": len(tasks),
               "scheduler": None if scheduler is None else str(getattr(scheduler, "scheduler_address",
                                                                       scheduler))}
        docs, pending, skipped = _split_done(store, tasks)
        run["n_skipped"] = len(skipped)
        if store.problems:
            run["unreadable_fits"] = dict(store.problems)
        if lock.note:
            run["lock_note"] = lock.note
        config["runs"].append(run)
        store.write_config(config)
        record = Recorder(store, run["run"], docs, ([s.id for s in subjects], names))
        try:
            run_tasks(pending, workers=workers, scheduler=scheduler, progress=progress,
                      on_done=record, desc=f"cohort {Path(out).name}")
            if cv == CV_TRIALS:  # the predictions need the fits: a second round
                pairs, _ = trial_pairs(subjects)
                ptasks = predict_tasks(pairs, names, record.docs, timeout_s)
                pdocs, ppending, pskipped = _split_done(store, ptasks)
                docs.update(pdocs)
                run.update(n_predictions=len(ptasks), n_predictions_skipped=len(pskipped))
                run_tasks(ppending, workers=workers, scheduler=scheduler, progress=progress,
                          on_done=record, desc=f"predict {Path(out).name}")
                pending = [*pending, *ppending]
        finally:
            run.update(finished=now_iso(), n_fitted=len(record.fitted),
                       interrupted=len(record.fitted) < len(pending))
            store.write_config(config)
            record.write_table()
        keys = [t.key for t in tasks]
        full = store.read_results()
        mine = set(keys)
        frame = full[[(s, m) in mine for s, m in zip(full.subject_id, full.model)]].reset_index(drop=True)
        result = CohortRun(store, frame, {k: docs[k] for k in keys if k in docs}, record.fitted,
                           skipped, problems=dict(store.problems), lock_note=lock.note)
        if summary:
            result.summary = write_summary(store.root)
        if cv == CV_TRIALS:
            result.cv_summary = write_cv_trials(store.root, subjects, names)
        elif cv is not None:
            result.cv_summary = write_cv(store.root, subjects, extra, cv)
    return result


def _split_done(store: CohortStore, tasks: Sequence[FitTask]):
    """(stored docs of the final pairs, tasks still to fit, keys skipped).  A stored fit is reused
    only if it was made with the task's options AND of the task's subject data (an edited
    subject file is refitted, never answered with the fit of its old data)."""
    docs: dict[tuple[str, str], dict[str, Any]] = {}
    pending, skipped = [], []
    for t in tasks:
        doc = store.final_fit(t.subject_id, t.model_variant, t.options, t.subject)
        if doc is not None:
            docs[t.key] = doc
            skipped.append(t.key)
        else:
            pending.append(t)
    return docs, pending, skipped


class Recorder:
    """Stores each finished fit at once: its JSON, a log line, and the rewritten results table."""

    def __init__(self, store: CohortStore, run_id: int, docs: dict, order: tuple[list[str], list[str]]) -> None:
        self.store, self.run_id, self.docs, self.order = store, run_id, docs, order
        self.rows = {(r["subject_id"], r["model"]): r for r in (fit_row(d) for d in store.fits())}
        self.fitted: list[tuple[str, str]] = []

    def __call__(self, doc: dict[str, Any]) -> None:
        if STOP_REQUESTED.is_set():
            # SIGTERM landed while this fit ran: CasADi may have swallowed it inside a solve and cut
            # a start short, so the fit is not stored as final; the rerun fits it again
            raise KeyboardInterrupt
        key = (doc["subject_id"], doc["model_variant"])
        self.store.write_fit(doc)
        self.store.append_log({"run": self.run_id, "subject_id": key[0], "model": key[1],
                               "status": doc["status"], "wall_s": (doc.get("batch") or {}).get("wall_s"),
                               "finished": now_iso()})
        self.docs[key] = doc
        self.rows[key] = fit_row(doc)
        self.fitted.append(key)
        self.write_table()

    def write_table(self) -> None:
        self.store.write_results(self.rows.values(), *self.order)
