"""Cohort batches: model variants, many fits on a process pool or dask, the on-disk store, the
summary beside the thesis.

Pipeline of :func:`run_cohort`: subjects (:func:`load_subjects`) x variants (:mod:`.variants`)
-> one :class:`~.batch.FitTask` each, run by :mod:`.batch` -> every finished fit stored at once
(:mod:`.store`: one JSON per fit, ``results.csv``, ``log.jsonl``) -> ``summary.json``/``.md``
(:mod:`.summary`); with ``cv`` the cross-validation fits and ``cv.csv``/``cv_summary.json``
(:mod:`.cv`).  :func:`load_store` reads a store back (:class:`StoredFit`, :class:`StoreError`).
"""
from .batch import FitTask, run_one, run_tasks
from .cv import CV_MODES, cv_summary, cv_table, cv_tasks, write_cv
from .run import CohortRun, build_tasks, load_subjects, run_cohort, stop_on_sigterm
from .store import CohortStore, StoredFit, StoreError, fit_row, load_store, resimulate
from .summary import cohort_summary, summary_markdown, thesis_symmetry_table, write_summary
from .variants import (FIT_DEFAULTS_VARIANT, SPATIOTEMPORAL_TARGETS, VARIANTS, resolve_variants,
                       subject_options, subject_seed)

__all__ = ["CV_MODES", "cv_summary", "cv_table", "cv_tasks", "write_cv", "FitTask", "run_one", "run_tasks", "CohortRun", "build_tasks", "load_subjects",
           "run_cohort", "stop_on_sigterm", "CohortStore", "StoredFit", "StoreError", "fit_row",
           "load_store", "resimulate", "cohort_summary", "summary_markdown",
           "thesis_symmetry_table", "write_summary", "SPATIOTEMPORAL_TARGETS", "VARIANTS", "FIT_DEFAULTS_VARIANT",
           "resolve_variants", "subject_options", "subject_seed"]
