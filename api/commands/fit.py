"""``slipfit fit SUBJECT.json [--out FIT.json] [--model] [--free] [--starts] [--seed] [--quiet]``."""
from __future__ import annotations

import argparse
import sys
from typing import Any

from slipfit.models.jsonio import write_json
from slipfit.models.laws import FIT_DEFAULT_COP, cop_law_names

from . import HELP
from .common import EXIT_FAILED, EXIT_OK, InvalidInput, check_output_file, load_json

#: Most multistart starts a fit may be asked for on the command line.
MAX_STARTS = 1000


def _progress(n: int, quiet: bool):
    """A tqdm bar over the ``n`` starts on stderr (None when quiet or stderr is not a terminal)."""
    if quiet or not sys.stderr.isatty():
        return None, None
    from tqdm.auto import tqdm

    bar = tqdm(total=n, desc="fit", unit="start", file=sys.stderr, leave=False)

    def step(record: Any) -> None:
        bar.update(1)
        bar.set_postfix_str(f"start {record.index}: {record.status}")

    return bar, step


def run(args: argparse.Namespace) -> int:
    """Fit the subject file of ``args``; exit 0 solved, 1 not solved, 2 invalid input."""
    from slipfit.fits.fitting.fit import fit
    from slipfit.fits.fitting.uncertainty import summary_lines
    from slipfit.fits.subjects.subject import Subject

    if args.out:
        check_output_file(args.out)
    if args.starts is not None and not 1 <= args.starts <= MAX_STARTS:
        raise InvalidInput(f"--starts {args.starts}: must be 1-{MAX_STARTS}")
    raw = load_json(args.subject, "SUBJECT")
    opts: dict[str, Any] = {}
    if args.model:
        opts["model"] = args.model
    if args.free:
        opts["free"] = args.free
    if args.starts is not None:
        opts["starts"] = args.starts
    if args.seed is not None:
        opts["seed"] = args.seed
    if args.noise_pct is not None or args.level is not None or args.profile:
        opts["uncertainty"] = {k: v for k, v in (("noise_pct", args.noise_pct),
                                                 ("level", args.level)) if v is not None}
        if args.profile:
            opts["uncertainty"]["method"] = "profile"
    try:
        subject = Subject.from_dict(raw)
    except ValueError as exc:
        if args.out:
            write_json(args.out, {"status": "invalid_input", "message": f"{args.subject}: {exc}"})
        raise InvalidInput(f"{args.subject}: {exc}") from None
    bar, step = _progress(args.starts if args.starts is not None else 8, args.quiet)
    if step is not None:
        opts["progress"] = step
    try:
        res = fit(subject, **opts)
    except ValueError as exc:
        if args.out:
            write_json(args.out, {"status": "invalid_input", "message": str(exc)})
        raise
    finally:
        if bar is not None:
            bar.close()
    d = res.to_dict()
    print(f"status: {d['status']}\nmessage: {d['message']}")
    if res.dof_summary():
        print(res.dof_summary())
    for name, row in (d.get("errors_pct") or {}).items():
        print(f"  {name}: " + ("  ".join(f"{k}: {v:.2f} %" for k, v in row.items())
                               if isinstance(row, dict) else f"{row:.2f} %"))
    for line in summary_lines(d.get("uncertainty")):
        print(line)
    for w in d.get("input_warnings") or []:
        print(f"input warning [{w['code']}]: {w['message']}")
    for w in d.get("quality_warnings") or []:
        print(f"quality warning [{w['code']}]: {w['message']}")
    if args.out:
        write_json(args.out, d)
    return EXIT_OK if res.solved else EXIT_FAILED


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit fit SUBJECT.json --out FIT.json [--model] [--free] [--starts] [--seed]``."""
    p = subparsers.add_parser(
        "fit", help=HELP["fit"],
        description="Fit a SLIP-COP walking model to SUBJECT.json (SPEC section 9); options given "
                    "here override the file's model/free. A solved fit lists its quality "
                    "warnings (poor errors or R^2, implausible gait).")
    p.add_argument("subject", metavar="SUBJECT.json")
    p.add_argument("--out", metavar="FIT.json", help="write the fit RESULT as JSON")
    p.add_argument("--model", help=f"COP law ({', '.join(cop_law_names())}; default "
                                   f"{FIT_DEFAULT_COP})")
    p.add_argument("--free", help="comma-separated free quantities, e.g. k.MP,k.LP,apex_speed")
    p.add_argument("--starts", type=int, default=None, help="multistart size (default 8)")
    p.add_argument("--seed", type=int, default=None, help="multistart seed (default 0)")
    p.add_argument("--noise-pct", type=float, default=None, metavar="P",
                   help="stated relative SD (%%) of every datum for the confidence intervals "
                        "(default: the subject's spread, else estimated from the residuals)")
    p.add_argument("--level", type=float, default=None, metavar="L",
                   help="confidence level of the intervals, in (0, 1) (default 0.9)")
    p.add_argument("--profile", action="store_true",
                   help="also profile intervals: each end a re-solved fit with that quantity held "
                        "fixed (one fit per end and iteration)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (none either when stderr is not a terminal)")
    p.set_defaults(func=run)
    return p
