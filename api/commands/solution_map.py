"""``slipfit map CASE.json --over NAME=lo:hi:n NAME=lo:hi:n [--workers W] [--out MAP/]``:
a solution map (thesis Fig. 3.9) by row-parallel continuation.

Writes ``MAP/map.csv`` and ``MAP/map.json`` (one row per grid point: the two quantities,
whether a verified periodic gait was found, walking speed, the periodic apex, the largest
|eigenvalue| of the apex return map and stable or not) and ``MAP/map.png``.

Angles: the CASE's angle parameters are in radians (SPEC).  ``NAME_deg=lo:hi:n`` gives an angle
axis in degrees.  ``td_angle=lo:hi:n`` with both ends above pi/2 (no touchdown angle in radians
is, SPEC range 0..pi/2) is read as degrees and the command says so; an axis with only one end
above pi/2 is refused (it is neither).
"""
from __future__ import annotations

import argparse
import math
import re
import sys

import numpy as np

from slipfit.models.jsonio import jsonable, write_json
from slipfit.models.paramspec import PARAM_SPECS
from slipfit.ocp.cases import ALL_CASES as builtin_cases

from . import HELP
from .common import EXIT_FAILED, EXIT_OK, InvalidInput, check_output_dir, load_case

_SPEC = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z0-9_]+)?)=([^:]+):([^:]+):([^:]+)$")


def _is_angle(name: str) -> bool:
    spec = PARAM_SPECS.get(name.partition(".")[0])
    return spec is not None and spec.kind == "angle"


def parse_over(text: str) -> tuple[str, np.ndarray, str | None]:
    """``NAME=lo:hi:n`` -> (quantity name, n values lo..hi, note or None).

    ``NAME_deg`` (an angle parameter) and an angle axis whose both ends exceed pi/2 are in
    degrees; the values returned are radians.  ValueError (one line) for a malformed spec,
    lo >= hi, n < 2, a non-number, or an angle axis mixing radians and degrees.
    """
    m = _SPEC.match(text.strip())
    if not m:
        raise InvalidInput(f"--over {text!r}: expected NAME=lo:hi:n (e.g. k=10:60:40 or "
                           f"td_angle_deg=15:25:40)")
    name, lo_s, hi_s, n_s = m.groups()
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise InvalidInput(f"--over {text!r}: lo and hi must be numbers") from None
    try:
        n = int(n_s)
    except ValueError:
        raise InvalidInput(f"--over {text!r}: n = {n_s!r} must be a whole number of points") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InvalidInput(f"--over {text!r}: lo and hi must be finite")
    if n < 2:
        raise InvalidInput(f"--over {text!r}: n = {n} must be >= 2 points")
    if not lo < hi:
        raise InvalidInput(f"--over {text!r}: lo = {lo:g} must be below hi = {hi:g}")
    note = None
    base, dot, leg = name.partition(".")
    if base.endswith("_deg"):
        name = base[:-4] + dot + leg
        if not _is_angle(name):
            raise InvalidInput(f"--over {text!r}: {name!r} is not an angle parameter; only angles "
                               f"take _deg")
        lo, hi = math.radians(lo), math.radians(hi)
    elif _is_angle(name):
        half = math.pi / 2
        if lo > half and hi > half:
            note = (f"--over {text}: {name} values above pi/2 cannot be radians (SPEC range "
                    f"0..pi/2); read as degrees {lo:g}..{hi:g} deg = {math.radians(lo):.4f}.."
                    f"{math.radians(hi):.4f} rad (write {base}_deg= to say so)")
            lo, hi = math.radians(lo), math.radians(hi)
        elif hi > half:
            raise InvalidInput(f"--over {text!r}: {name} is in radians (0..pi/2) but hi = {hi:g} is "
                               f"not; for degrees write {base}_deg={lo_s}:{hi_s}:{n_s}")
    return name, np.linspace(lo, hi, n), note


def run(args: argparse.Namespace) -> int:
    """Compute and write the map; exit 0 when some point solved, 1 when none did."""
    from slipfit.ocp.pool import default_workers
    from slipfit.models.case import parse_case
    from slipfit.ocp.solution_map import check_axis, map_case, solution_map

    if len(args.over) != 2:
        raise InvalidInput(f"--over needs exactly two NAME=lo:hi:n axes, got {len(args.over)}")
    if args.workers is not None and args.workers < 1:
        raise InvalidInput(f"--workers {args.workers}: must be >= 1")
    if args.probe < 0:
        raise InvalidInput(f"--probe {args.probe}: must be >= 0 (0: off)")
    axes = [parse_over(t) for t in args.over]
    case = load_case(args.case)
    c = parse_case(map_case(case))
    for name, vals, _ in axes:
        check_axis(c, name)
    out = check_output_dir(args.out)  # before any solve
    for _, _, note in axes:
        if note:
            print(note, file=sys.stderr)
    workers = args.workers or default_workers()
    (xn, xv, _), (yn, yv, _) = axes
    df = solution_map(case, x=(xn, xv), y=(yn, yv), output="speed", workers=workers,
                      stability=True, progress=not args.no_progress, probe=args.probe)
    for name in (xn, yn):
        if _is_angle(name):
            df[f"{name}_deg"] = np.degrees(df[name])

    csv = out / "map.csv"
    df.drop(columns=["params"]).to_csv(csv, index=False)
    notes = [n for _, _, n in axes if n]
    write_json(out / "map.json", {"x": xn, "y": yn, "notes": notes,
                                  "attrs": jsonable(dict(df.attrs)),
                                  "points": jsonable(df.to_dict(orient="records"))})
    from slipfit.fits.report.plots import plot_stability_map

    png = plot_stability_map(df, out / "map.png", title=args.case)
    n_ok = int(df["solved"].sum())
    n_st = int((df["stable"] == True).sum())  # noqa: E712 - object column (None where unsolved)
    print(f"{n_ok} of {len(df)} points periodic ({n_st} stable) in {df.attrs['wall_s']:.1f} s on "
          f"{workers} worker(s); wrote {csv}, {out / 'map.json'}, {png}")
    return EXIT_OK if n_ok else EXIT_FAILED


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit map``."""
    p = subparsers.add_parser(
        "map", help=HELP["map"],
        description="Solve the periodic gait of a CASE at every point of a grid over two "
                    "quantities by warm-started continuation along rows, in parallel over rows; "
                    "writes MAP/map.csv, map.json and map.png (periodic or not, stability from "
                    "the apex return map, walking speed).  Angles are radians as in the CASE; "
                    "NAME_deg=lo:hi:n gives degrees, and an angle axis with both ends above pi/2 "
                    "(e.g. td_angle=15:25:40) is read as degrees, with a note.")
    p.add_argument("case", metavar="CASE.json", help="CASE file, or builtin:NAME "
                   f"({', '.join(builtin_cases)})")
    p.add_argument("--over", nargs="+", required=True, metavar="NAME=lo:hi:n",
                   help="two axes, e.g. k=10:60:40 td_angle_deg=15:25:40 (first: x, marched "
                        "along; second: y, one row each)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes (default: the cores available)")
    p.add_argument("--out", default="MAP", metavar="MAP/", help="output folder (default MAP)")
    p.add_argument("--probe", type=int, default=0, metavar="N",
                   help="also cold-solve every N-th unreached point of every N-th row, to find "
                        "islands of periodic gaits the continuation cannot reach (slower; "
                        "default 0: off)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


__all__ = ["add_parser", "parse_over", "run"]
