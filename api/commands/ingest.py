"""``slipfit ingest FILES... --mass KG [--belt-speed M/S] ... --out SUBJECT.json [--plot]``."""
from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

from slipfit.fits.ingest.pipeline import ingest, write_subject
from slipfit.fits.ingest.io import IngestWarning
from slipfit.models.plausibility import warning_text

from . import HELP
from .common import InvalidInput, check_output_file


def _plates(text: str | None) -> list[str] | None:
    if text is None:
        return None
    feet = [p.strip() for p in text.split(",")]
    if not all(feet):
        raise InvalidInput(f"--plates {text!r}: give the foot of each plate in order, e.g. R,L")
    return feet


def _check_inputs(args: argparse.Namespace) -> list[dict[str, str]]:
    """The files, numbers and --out of ``args`` before reading anything: one line naming what
    is wrong (:class:`InvalidInput`), else the plausibility warnings
    (:mod:`slipfit.models.plausibility`)."""
    from slipfit.models import plausibility as pl

    for f in args.files:
        p = Path(f)
        if p.is_dir():
            raise InvalidInput(f"{f}: is a folder, not a force, ExternalLoads or marker file")
        if not p.is_file():
            raise InvalidInput(f"{f}: file not found")
    check_output_file(args.out)
    if not (math.isfinite(args.mass) and args.mass > 0):
        raise InvalidInput(f"--mass {args.mass:g}: the body mass must be a positive number of kg")
    findings = pl.check_body_mass(args.mass, "--mass")
    if args.leg_length is not None:
        if not (math.isfinite(args.leg_length) and args.leg_length > 0):
            raise InvalidInput(f"--leg-length {args.leg_length:g}: must be a positive number of m")
        findings += pl.check_leg_length(args.leg_length, "--leg-length")
    if args.height is not None and not (math.isfinite(args.height) and 0 < args.height < 3):
        raise InvalidInput(f"--height {args.height:g}: must be a body height in m (0-3)")
    if args.belt_speed is not None:
        findings += pl.check_belt_speed(args.belt_speed, "--belt-speed")
        if args.leg_length:
            findings += [f for f in pl.check_walking_speed(args.belt_speed, args.leg_length,
                                                           "--belt-speed") if f.level == "error"]
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        raise InvalidInput(f"--threshold {args.threshold:g}: must be a positive force in N")
    return pl.raise_errors(findings)


def run(args: argparse.Namespace) -> int:
    """Ingest the files of ``args`` into a subject JSON (and a figure with ``--plot``); exit 0.
    Bad input (IngestError and other ValueErrors): one line, exit 2."""
    found = _check_inputs(args)
    out = Path(args.out)
    try:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always", IngestWarning)
            subject, analyses = ingest(
                args.files, args.mass, belt_speed=args.belt_speed, leg_length_m=args.leg_length,
                height_m=args.height, threshold_n=args.threshold, events=args.events,
                refine_events=args.refine_events, subject_id=args.id, plates=_plates(args.plates),
                kinematic_events=not args.no_marker_events, return_analyses=True)
    except ValueError as exc:
        raise InvalidInput(str(exc)) from None
    notes = subject["provenance"]["warnings"]
    notes += [warning_text([w]) for w in found]
    write_subject(subject, out)
    msg = (f"wrote {out}: {len(subject['targets'])} targets, legs {subject['legs']}, "
           f"{len(subject['provenance']['missing'])} missing, "
           f"{len(subject['provenance']['warnings'])} warnings")
    if args.plot:
        from slipfit.fits.ingest.plot import plot_trial
        png = plot_trial(analyses, out.with_suffix(".png"), title=subject["id"])
        msg += f"; figure {png}"
    print(msg)
    for n in notes:
        if n.startswith("["):  # the named plausibility warnings (slipfit.models.plausibility)
            print(f"warning {n}")
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit ingest``."""
    p = subparsers.add_parser("ingest", help=HELP["ingest"],
                              description=ingest.__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+",
                   help=".mot/.sto/.c3d/.csv force files, ExternalLoads .xml, .trc markers")
    p.add_argument("--mass", type=float, required=True, help="body mass, kg")
    p.add_argument("--belt-speed", type=float, default=None,
                   help="treadmill belt speed, m/s (positive; required for a treadmill recording)")
    p.add_argument("--leg-length", type=float, default=None, help="leg length l0, m (else eq. 4.1)")
    p.add_argument("--height", type=float, default=None, help="body height, m (cross-check)")
    p.add_argument("--threshold", type=float, default=20.0, help="vertical force threshold, N")
    p.add_argument("--events", choices=("force", "cop"), default="force")
    p.add_argument("--refine-events", action="store_true",
                   help="extrapolate TD/LO to zero force")
    p.add_argument("--plates", default=None, metavar="R,L",
                   help="feet of the C3D plates in order (default: from the foot markers)")
    p.add_argument("--no-marker-events", action="store_true",
                   help="no kinematic foot events (Zeni et al. 2008) for contacts off the plates")
    p.add_argument("--id", default=None, help="subject id (default: first file's name)")
    p.add_argument("--plot", action="store_true",
                   help="also write a figure (forces, events, COP per foot) beside --out (.png)")
    p.add_argument("--out", required=True, help="output subject JSON")
    p.set_defaults(func=run)
    return p
