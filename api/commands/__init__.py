"""The ``slipfit`` subcommands, one module each (its argparse parser and its run function).

Every module has ``add_parser(subparsers)``, which registers the subcommand and sets ``func`` to
its ``run(args) -> exit code``; :data:`COMMANDS` lists them in the order of ``slipfit --help``.
"""
from __future__ import annotations

from . import cohort, fit, ingest, ingest_dir, predict, report, simulate, solution_map, solve

COMMANDS = (simulate, solve, solution_map, ingest, ingest_dir, fit, predict, cohort, report)

__all__ = ["COMMANDS", "cohort", "fit", "ingest", "ingest_dir", "predict", "report", "simulate", "solution_map", "solve"]
