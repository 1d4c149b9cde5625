"""``slipfit ingest-dir DIR --subjects META.csv --out STUDY/ [--pattern RE] [--plot]``."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from slipfit.fits.ingest.study import SCHREIBER_PATTERN, ingest_dir

from . import HELP
from .common import InvalidInput, check_output_dir


def run(args: argparse.Namespace) -> int:
    """Ingest every trial of a lab folder; exit 0 when at least one trial was ingested (bad trials
    are listed), 2 for bad input or when none could be."""
    from slipfit.models import plausibility as pl

    for path, what in ((args.dir, "DIR"), (args.subjects, "--subjects")):
        if what == "DIR" and not Path(path).is_dir():
            raise InvalidInput(f"{path}: no such folder")
        if what != "DIR" and not Path(path).is_file():
            raise InvalidInput(f"--subjects {path}: file not found")
    if args.workers is not None and args.workers < 1:
        raise InvalidInput(f"--workers {args.workers}: must be >= 1")
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        raise InvalidInput(f"--threshold {args.threshold:g}: must be a positive force in N")
    options = {"threshold_n": args.threshold}
    if args.belt_speed is not None:
        pl.raise_errors(pl.check_belt_speed(args.belt_speed, "--belt-speed"))
        options["belt_speed"] = args.belt_speed
    check_output_dir(args.out)
    try:
        res = ingest_dir(args.dir, args.subjects, args.out, pattern=args.pattern,
                         prefer=args.prefer, workers=args.workers, progress=not args.no_progress,
                         plot=args.plot, options=options)
    except ValueError as exc:
        raise InvalidInput(str(exc)) from None
    print(f"wrote {res.out}: {len(res.table)} trials in trials.csv, {len(res.conditions)} "
          f"conditions in conditions.csv, {len(res.bad)} bad trials in bad_trials.csv")
    for _, b in res.bad.iterrows():
        print(f"  bad trial {b['subject']} {b['condition']} {b['trial']}: {b['reason']}")
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit ingest-dir``."""
    from slipfit.fits.ingest import study
    p = subparsers.add_parser("ingest-dir", help=HELP["ingest-dir"],
                              description=study.__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", help="lab folder (subjects / conditions / trials)")
    p.add_argument("--subjects", required=True, metavar="META.csv",
                   help="one row per subject: id, mass and optionally height, leg_length_m")
    p.add_argument("--out", required=True, metavar="STUDY", help="output folder")
    p.add_argument("--pattern", default=SCHREIBER_PATTERN,
                   help="regular expression with the named groups subject, condition, trial, "
                        "matched against each force file's path under DIR (default: the "
                        "Schreiber & Moissenet layout SUBJECT/[dynamic/]SUBJECT_C4_05_grf.mot)")
    p.add_argument("--prefer", choices=("mot", "c3d"), default="mot",
                   help="when a trial has both a .mot and a .c3d (default mot)")
    p.add_argument("--threshold", type=float, default=20.0, help="vertical force threshold, N")
    p.add_argument("--belt-speed", type=float, default=None, help="treadmill belt speed, m/s")
    p.add_argument("--workers", type=int, default=None,
                   help="processes (default: CPU count; 1: in-process)")
    p.add_argument("--plot", action="store_true", help="a figure per trial in STUDY/plots/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p
