"""``slipfit report DIR [--no-map] [--subjects ...] [--map-grid N] [--map-fit ID[__MODEL]]
[--map-budget S] [--html]``: figures and a Markdown report of a store of fits."""
from __future__ import annotations

import argparse
from pathlib import Path

from slipfit.fits.report.build import FIGURES_DIR, MAP_BUDGET_S, build_report
from slipfit.models.status import Status

from . import HELP
from .common import InvalidInput, check_output_dir


def run(args: argparse.Namespace) -> int:
    """Write the report of the store of ``args``; exit 0, or 2 for a store without fits."""
    if not Path(args.dir).is_dir():
        raise InvalidInput(f"{args.dir}: no such store folder")
    if args.map_grid < 1:
        raise InvalidInput(f"--map-grid {args.map_grid}: must be >= 1")
    check_output_dir(args.dir, "DIR", create=False)  # the report is written into the store
    rep = build_report(args.dir, solution_map=not args.no_map, subjects=args.subjects,
                       map_grid=args.map_grid, map_fit=args.map_fit,
                       map_budget_s=args.map_budget if args.map_budget > 0 else None,
                       html=args.html)
    n_ok = sum(f.status == Status.SOLVED for f in rep.fits)
    print(f"report: {rep.markdown}" + (f" and {rep.html}" if rep.html else ""))
    print(f"  {len(rep.fits)} fits ({n_ok} solved), {len(rep.figures)} figures in "
          f"{rep.markdown.parent / FIGURES_DIR}, {rep.wall_s:.1f} s")
    for n in rep.notes:
        print(f"  note: {n}")
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit report DIR [--no-map] [--subjects ...] [--map-grid N]
    [--map-fit ID[__MODEL]] [--map-budget S] [--html]``."""
    p = subparsers.add_parser(
        "report", help=HELP["report"],
        description="Write DIR/report.md and PNG figures in DIR/figures from a store written by "
                    "the batch layer (DIR/fits/*.json, DIR/results.csv, DIR/config.json, "
                    "optional DIR/summary.json). Exit 2 if DIR has no fits.")
    p.add_argument("dir", metavar="DIR", help="the store directory")
    p.add_argument("--no-map", action="store_true", help="skip the solution map (the slow part)")
    p.add_argument("--subjects", nargs="+", metavar="ID", default=None,
                   help="report only these subject ids (space- or comma-separated)")
    p.add_argument("--map-grid", type=int, default=6, metavar="N",
                   help="points per axis of the solution map (default 6)")
    p.add_argument("--map-fit", metavar="ID[__MODEL]", default=None,
                   help="fit to draw the solution map around (default: the first solved fit)")
    p.add_argument("--map-budget", type=float, default=MAP_BUDGET_S, metavar="S",
                   help=f"wall-time budget of the solution map's solves in s (default "
                        f"{MAP_BUDGET_S:g}; 0: no limit)")
    p.add_argument("--html", action="store_true", help="also write DIR/report.html")
    p.set_defaults(func=run)
    return p
