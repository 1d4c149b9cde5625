"""``slipfit solve CASE.json|builtin:NAME [--out RESULT.json] [--intervals N]``: periodic gait."""
from __future__ import annotations

import argparse

from slipfit.models.jsonio import write_json
from slipfit.models.status import SPEC_STATUSES, Status
from slipfit.ocp.cases import ALL_CASES as builtin_cases

from . import HELP
from .common import EXIT_FAILED, EXIT_OK, InvalidInput, check_output_file, load_case, summarise


def run(args: argparse.Namespace) -> int:
    """Solve the CASE of ``args``; exit 0 solved, 1 not solved, 2 invalid input."""
    from slipfit.ocp import nlpcache
    from slipfit.ocp.solve import MESH_LIMITS, solve

    # one process per solve: a newly stored NLP is compiled in the background for the next run
    # (SLIPFIT_CACHE_COMPILE overrides: 1 now, 0 never)
    nlpcache.set_default_compile("background")
    if args.out:
        check_output_file(args.out)
    if args.intervals is not None and not MESH_LIMITS[0] <= args.intervals <= MESH_LIMITS[1]:
        raise InvalidInput(f"--intervals {args.intervals}: shooting intervals per phase must be "
                           f"{MESH_LIMITS[0]}-{MESH_LIMITS[1]} (default: chosen from the leg "
                           f"stiffness)")
    case = load_case(args.case)
    opts = {}
    if args.intervals is not None:
        opts["n_intervals"] = args.intervals
    result = solve(case, **opts)
    if args.out:
        write_json(args.out, result)
    if result["status"] == Status.INVALID_INPUT:
        raise InvalidInput(f"{args.case}: {result['message']}")
    print(summarise(result))
    return EXIT_OK if result["status"] == Status.SOLVED else EXIT_FAILED


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit solve``."""
    p = subparsers.add_parser(
        "solve", help=HELP["solve"],
        description="Solve a CASE (SPEC section 9) for its periodic gait; free quantities are kept "
                    "closest to their given values. RESULT status: "
                    + " | ".join(SPEC_STATUSES) + ".")
    p.add_argument("case", metavar="CASE.json",
                   help="CASE file, or builtin:NAME for a built-in case of slipfit.ocp.cases "
                        f"({', '.join(builtin_cases)})")
    p.add_argument("--out", metavar="RESULT.json", help="write the RESULT as JSON")
    p.add_argument("--intervals", type=int, default=None,
                   help="shooting intervals per phase (default: chosen from the leg stiffness)")
    p.set_defaults(func=run)
    return p
