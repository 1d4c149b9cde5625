"""``slipfit simulate CASE.json [--steps N] [--out RESULT.json]``: event-driven simulation."""
from __future__ import annotations

import argparse

from slipfit.models.jsonio import write_json

from . import HELP
from .common import EXIT_FAILED, EXIT_OK, InvalidInput, check_output_file, load_json, summarise

#: Most steps one simulation may take (each is an event-driven integration of a few phases).
MAX_STEPS = 10000


def run(args: argparse.Namespace) -> int:
    """Simulate the CASE of ``args``; exit 0 simulated, 1 fell, 2 invalid input."""
    from slipfit.models.simulate import simulate_case

    if not 1 <= args.steps <= MAX_STEPS:
        raise InvalidInput(f"--steps {args.steps}: the number of steps must be 1-{MAX_STEPS}")
    if args.out:
        check_output_file(args.out)
    case = load_json(args.case, "CASE")
    result = simulate_case(case, steps=args.steps)
    if result["status"] == "invalid_input":
        if args.out:
            write_json(args.out, result)
        raise InvalidInput(f"{args.case}: {result['message']}")
    print(summarise(result))
    if args.out:
        write_json(args.out, result)
    return EXIT_OK if result["status"] == "simulated" else EXIT_FAILED


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit simulate``."""
    p = subparsers.add_parser(
        "simulate", help=HELP["simulate"],
        description="Event-driven simulation of a CASE (SPEC section 9) from CASE.apex; prints the "
                    "section 6 outputs and writes a RESULT (status simulated | fell | invalid_input).")
    p.add_argument("case", metavar="CASE.json", help="CASE file with model, params and apex")
    p.add_argument("--steps", type=int, default=2, help="number of steps (default 2 = one stride)")
    p.add_argument("--out", metavar="RESULT.json", help="write the RESULT as JSON")
    p.set_defaults(func=run)
    return p
