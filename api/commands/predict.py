"""``slipfit predict FIT.json --speed V [--out RESULT.json] [--no-intervals]``: the fitted subject
walking at another speed (SPEC section 9)."""
from __future__ import annotations

import argparse
import math

from slipfit.models.jsonio import write_json

from . import HELP
from .common import EXIT_FAILED, EXIT_OK, InvalidInput, check_output_file, load_json, summarise


def _speed(text: str) -> float:
    """The ``--speed`` value in m/s (InvalidInput naming it unless a finite positive number)."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise InvalidInput(f"--speed {text!r}: not a number (the walking speed in m/s)") from None
    if not math.isfinite(v) or v <= 0:
        raise InvalidInput(f"--speed {text}: the walking speed must be a finite positive number "
                           "(m/s)")
    return v


def run(args: argparse.Namespace) -> int:
    """Predict the gait of ``args.fit`` at ``args.speed``; exit 0 solved, 1 the speed not reached,
    2 invalid input (a fit that is not solved, a bad speed, an unwritable --out)."""
    from slipfit.fits.fitting.predict import predict

    if args.out:
        check_output_file(args.out)
    speed = _speed(args.speed)
    fit = load_json(args.fit, "FIT")
    try:
        result = predict(fit, walking_speed=speed, intervals=not args.no_intervals)
    except ValueError as exc:
        raise InvalidInput(f"{args.fit}: {exc}") from None
    if args.out:
        write_json(args.out, result)
    print(summarise(result))
    p = result["prediction"]
    print(f"prediction: {p['touchdown']}; decided by the speed: {', '.join(p['decided_by_speed'])}; "
          f"kept: {', '.join(p['kept'])}")
    iv = result.get("intervals") or {}
    print("intervals: " + (f"{iv['level']:.0%} from the fit's covariance ({', '.join(iv['labels'])})"
                           if iv.get("available") else f"none ({iv.get('reason')})"))
    return EXIT_OK if result["status"] == "solved" else EXIT_FAILED


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit predict FIT.json --speed V [--out RESULT.json]``."""
    p = subparsers.add_parser(
        "predict", help=HELP["predict"],
        description="Predict the periodic gait of a solved FIT (slipfit fit --out FIT.json) at "
                    "walking speed V m/s (stride length / stride time, never the apex speed): the "
                    "fitted parameters kept, the apex speed (and, where the periodicity or the "
                    "speed needs it, the touchdown law's parameter, least change from the fit) "
                    "decided by the speed. Intervals from the fit's uncertainty record, if any.")
    p.add_argument("fit", metavar="FIT.json")
    p.add_argument("--speed", required=True, metavar="V", help="walking speed, m/s")
    p.add_argument("--out", metavar="RESULT.json", help="write the RESULT as JSON")
    p.add_argument("--no-intervals", action="store_true",
                   help="do not propagate the fit's covariance to intervals (faster)")
    p.set_defaults(func=run)
    return p
