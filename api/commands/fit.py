"""``slipfit fit SUBJECT.json [--out FIT.json] [--model] [--free] [--starts] [--seed]``."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from slipfit.models.jsonio import write_json
from slipfit.models.laws import FIT_DEFAULT_COP, cop_law_names


def run(args: argparse.Namespace) -> int:
    """Fit the subject file of ``args``; exit 0 solved, 1 not solved, 2 invalid input."""
    from slipfit.fits.fitting.fit import fit

    try:
        raw = json.loads(Path(args.subject).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        print(f"slipfit fit: invalid input: cannot read {args.subject}: {exc}", file=sys.stderr)
        return 2
    opts: dict[str, Any] = {}
    if args.model:
        opts["model"] = args.model
    if args.free:
        opts["free"] = args.free
    if args.starts is not None:
        opts["starts"] = args.starts
    if args.seed is not None:
        opts["seed"] = args.seed
    try:
        res = fit(raw, **opts)
    except ValueError as exc:
        print(f"slipfit fit: invalid input: {exc}", file=sys.stderr)
        if args.out:
            write_json(args.out, {"status": "invalid_input", "message": str(exc)})
        return 2
    d = res.to_dict()
    print(f"status: {d['status']}\nmessage: {d['message']}")
    if res.dof_summary():
        print(res.dof_summary())
    for name, row in (d.get("errors_pct") or {}).items():
        print(f"  {name}: " + ("  ".join(f"{k}: {v:.2f} %" for k, v in row.items())
                               if isinstance(row, dict) else f"{row:.2f} %"))
    if args.out:
        write_json(args.out, d)
    return 0 if res.solved else 1


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``slipfit fit SUBJECT.json --out FIT.json [--model] [--free] [--starts] [--seed]``."""
    p = subparsers.add_parser(
        "fit", help="fit the model to a subject's gait data",
        description="Fit a SLIP-COP walking model to SUBJECT.json (SPEC section 9); options given "
                    "here override the file's model/free.")
    p.add_argument("subject", metavar="SUBJECT.json")
    p.add_argument("--out", metavar="FIT.json", help="write the fit RESULT as JSON")
    p.add_argument("--model", help=f"COP law ({', '.join(cop_law_names())}; default "
                                   f"{FIT_DEFAULT_COP})")
    p.add_argument("--free", help="comma-separated free quantities, e.g. k.MP,k.LP,apex_speed")
    p.add_argument("--starts", type=int, default=None, help="multistart size (default 8)")
    p.add_argument("--seed", type=int, default=None, help="multistart seed (default 0)")
    p.set_defaults(func=run)
    return p
