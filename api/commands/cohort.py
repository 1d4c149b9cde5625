"""``slipfit cohort NAME_OR_FILE --models M1,M2 --out DIR [...]``: batch fits into a store."""
from __future__ import annotations

import argparse
import os
import sys

from slipfit.fits.cohort.cv import CV_FILES, CV_MODES, check_cv_mode, headline
from slipfit.fits.cohort.run import run_cohort, stop_on_sigterm
from slipfit.fits.cohort.summary import format_number
from slipfit.fits.cohort.variants import VARIANTS
from slipfit.models.laws import FIT_DEFAULT_COP

from . import HELP
from .common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, InvalidInput, check_output_dir


def run(args: argparse.Namespace) -> int:
    """Fit the cohort of ``args``; exit 0 all solved, 1 some not, 2 invalid input, 130 interrupted."""
    for name in ("workers", "starts"):
        v = getattr(args, name)
        if v is not None and v < 1:
            raise InvalidInput(f"--{name} {v}: must be >= 1")
    if args.timeout is not None and not args.timeout > 0:
        raise InvalidInput(f"--timeout {args.timeout:g}: must be a positive number of seconds")
    try:
        check_cv_mode(args.cv)
    except ValueError as exc:
        raise InvalidInput(str(exc)) from None
    check_output_dir(args.out)
    try:
        with stop_on_sigterm():
            res = run_cohort(args.source, args.out, args.models,
                             workers=args.workers if args.workers is not None else (os.cpu_count() or 1),
                             scheduler=args.scheduler, starts=args.starts, seed=args.seed,
                             timeout_s=args.timeout, subject_ids=args.subjects,
                             progress=not args.no_progress, identifiability=args.identifiability,
                             cv=args.cv)
    except ImportError as exc:  # --scheduler without the dask extra
        raise InvalidInput(str(exc)) from None
    except KeyboardInterrupt:
        print(f"slipfit cohort: interrupted; finished fits are stored in {args.out}; rerun to continue",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if res.lock_note:
        print(f"note: {res.lock_note}", file=sys.stderr)
    for name, why in sorted(res.problems.items()):
        print(f"warning: {why}: not counted as a fit; a run with its subject and model fits "
              f"it again", file=sys.stderr)
    print(f"{len(res.docs)} fits ({len(res.fitted)} fitted now, {len(res.skipped)} stored before): "
          + ", ".join(f"{k} {v}" for k, v in sorted(res.statuses.items())))
    if res.summary:
        for name, s in res.summary["variants"].items():
            e = s["errors"]["ours"]
            print(f"  {name}: median error {format_number(e['median_pct'])} %, share < 10 % "
                  f"{format_number(e['share_below_10'], '.2f')} over {e['n_subjects']} solved subjects")
    if res.cv_summary:
        for name in res.cv_summary["variants"]:
            print("  " + headline(res.cv_summary, name))
        files = CV_FILES[res.cv_summary["mode"]]
        print(f"cross-validation: {res.store.root / files[0]}, {res.store.root / files[1]}")
    print(f"results: {res.store.results_path}")
    return EXIT_OK if res.all_solved else EXIT_FAILED


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit cohort NAME_OR_FILE --models M1,M2 --out DIR [...]``."""
    p = subparsers.add_parser(
        "cohort", help=HELP["cohort"],
        description="Fit every subject of a cohort (built-in 'stroke', a CSV of subjects in the "
                    "columns of Subject.to_row, or a folder of subject JSON files) with each model "
                    "variant; one JSON per fit in "
                    "DIR/fits/, DIR/results.csv, DIR/summary.md. A rerun skips finished fits. "
                    "Exit 0: all solved, 1: some not solved, 2: invalid input, 130: interrupted.")
    p.add_argument("source", metavar="NAME_OR_FILE",
                   help="'stroke', a subjects CSV file (e.g. slipfit ingest-dir's trials.csv) or a "
                        "folder of subject JSON files")
    p.add_argument("--models", default=FIT_DEFAULT_COP,
                   help=f"comma-separated variants ({', '.join(VARIANTS)}); default {FIT_DEFAULT_COP}")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: CPU count; 1: in-process)")
    p.add_argument("--scheduler", default=None, metavar="ADDR", help="dask.distributed scheduler address (needs the dask extra)")
    p.add_argument("--starts", type=int, default=8, help="multistart size per fit (default 8)")
    p.add_argument("--seed", type=int, default=0, help="batch seed (default 0)")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="per-fit wall-time budget, s (default none)")
    p.add_argument("--subjects", default=None, metavar="ID1,ID2", help="only these subject ids")
    p.add_argument("--no-identifiability", dest="identifiability", action="store_false",
                   help="skip the free parameters' identifiability (on by default)")
    p.add_argument("--cv", default=None, metavar="MODE",
                   help=f"also cross-validate: {', '.join(CV_MODES)} (each target value left out in "
                        "turn and predicted by the fit to the rest: DIR/cv.csv, DIR/cv_summary.json; "
                        "or each trial of a participant predicted at its walking speed from the fit "
                        "of another trial: DIR/cv_trials.csv, DIR/cv_trials_summary.json)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p
