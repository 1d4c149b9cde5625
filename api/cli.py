"""Command-line interface ``slipfit`` (SPEC section 9).

Subcommands are added by ``_add_<name>(subparsers)`` functions that register a parser and set
``func`` (called with the parsed arguments, returning the exit code).  Exit codes: 0 success,
1 a fallen gait (or an unsuccessful solve), 2 invalid input (message on stderr).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from slipfit.models.jsonio import write_json

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


class _InvalidInput(Exception):
    pass


def load_json(path: str) -> Any:
    """Read a JSON file; raise :class:`_InvalidInput` with a readable message."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise _InvalidInput(f"file not found: {path}") from None
    except json.JSONDecodeError as exc:
        raise _InvalidInput(f"{path} is not valid JSON: {exc}") from None


def _fmt(v: Any) -> str:
    if isinstance(v, dict):
        return "  ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def summarise(result: dict[str, Any]) -> str:
    """Readable summary of a RESULT: status, message, outputs with units."""
    from slipfit.models.outputs import output_unit

    lines = [f"status: {result.get('status')}", f"message: {result.get('message')}"]
    if result.get("periodicity_residual") is not None:
        lines.append(f"periodicity residual: {result['periodicity_residual']:.3g}")
    for key, si in (("outputs", False), ("outputs_si", True)):
        outs = result.get(key)
        if not outs:
            continue
        lines.append(f"{key} ({'SI' if si else 'non-dimensional'}):")
        for name, value in outs.items():
            lines.append(f"  {name:20s} {_fmt(value)}  [{output_unit(name, si)}]")
    return "\n".join(lines)


# -- simulate ---------------------------------------------------------------------------------

def _run_simulate(args: argparse.Namespace) -> int:
    from slipfit.models.simulate import simulate_case

    if args.steps < 1:
        raise _InvalidInput(f"--steps = {args.steps} must be >= 1")
    case = load_json(args.case)
    result = simulate_case(case, steps=args.steps)
    if result["status"] == "invalid_input":
        print(f"slipfit simulate: invalid input: {result['message']}", file=sys.stderr)
        if args.out:
            write_json(args.out, result)
        return EXIT_INVALID
    print(summarise(result))
    if args.out:
        write_json(args.out, result)
    return EXIT_OK if result["status"] == "simulated" else EXIT_FAILED


def _add_simulate(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "simulate", help="simulate a CASE from its apex state (no solving)",
        description="Event-driven simulation of a CASE (SPEC section 9) from CASE.apex; prints the "
                    "section 6 outputs and writes a RESULT (status simulated | fell | invalid_input).")
    p.add_argument("case", metavar="CASE.json", help="CASE file with model, params and apex")
    p.add_argument("--steps", type=int, default=2, help="number of steps (default 2 = one stride)")
    p.add_argument("--out", metavar="RESULT.json", help="write the RESULT as JSON")
    p.set_defaults(func=_run_simulate)


# -- solve ------------------------------------------------------------------------------------

def _run_solve(args: argparse.Namespace) -> int:
    from slipfit.ocp.solve import solve

    if args.case.startswith("builtin:"):
        from slipfit.ocp.cases import ALL_CASES

        name = args.case.split(":", 1)[1]
        if name not in ALL_CASES:
            raise _InvalidInput(f"unknown built-in case {name!r}; known: {sorted(ALL_CASES)}")
        case = ALL_CASES[name]()
    else:
        case = load_json(args.case)
    opts = {}
    if args.intervals is not None:
        opts["n_intervals"] = args.intervals
    result = solve(case, **opts)
    if args.out:
        write_json(args.out, result)
    if result["status"] == "invalid_input":
        print(f"slipfit solve: invalid input: {result['message']}", file=sys.stderr)
        return EXIT_INVALID
    print(summarise(result))
    return EXIT_OK if result["status"] == "solved" else EXIT_FAILED


def _add_solve(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "solve", help="find the periodic gait of a CASE (multi-phase NLP, IPOPT), verified",
        description="Solve a CASE (SPEC section 9) for its periodic gait; free quantities are kept "
                    "closest to their given values. RESULT status: solved | infeasible | "
                    "not_converged | failed_verification | invalid_input.")
    p.add_argument("case", metavar="CASE.json",
                   help="CASE file, or builtin:NAME for a built-in case of slipfit.ocp.cases "
                        "(geyer_2006, tan_4, tan_3, tan_2.1, omega1, omega2, vbla, asymmetric_fixed, "
                        "asymmetric_omega2, stiff)")
    p.add_argument("--out", metavar="RESULT.json", help="write the RESULT as JSON")
    p.add_argument("--intervals", type=int, default=None,
                   help="shooting intervals per phase (default: chosen from the leg stiffness)")
    p.set_defaults(func=_run_solve)


def _add_fits_commands(sub: argparse._SubParsersAction) -> None:
    """Subcommands of the fits layer (each registered by its own module)."""
    from slipfit.fits.cohort import add_cohort_parser
    from slipfit.fits.fit import add_fit_parser
    from slipfit.fits.ingest import add_ingest_parser
    from slipfit.fits.report import add_report_parser

    for add in (add_ingest_parser, add_fit_parser, add_cohort_parser, add_report_parser):
        add(sub)


def build_parser() -> argparse.ArgumentParser:
    """The ``slipfit`` parser; add a subcommand with an ``_add_<name>(subparsers)`` function."""
    from slipfit import __version__

    parser = argparse.ArgumentParser(
        prog="slipfit", description="Fit and simulate SLIP walking models with a moving centre of "
                                    "pressure (non-dimensional model, SI outputs with a subject).")
    parser.add_argument("--version", action="version", version=f"slipfit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_simulate(sub)
    _add_solve(sub)
    _add_fits_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``slipfit`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_INVALID
    try:
        return args.func(args)
    except _InvalidInput as exc:
        print(f"slipfit {args.command}: invalid input: {exc}", file=sys.stderr)
        return EXIT_INVALID


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
