"""Build the gait atlas shipped with slipfit (``slipfit/ocp/atlas_data/*.json``).

For every structure of the built-in laws (COP law x touchdown law x symmetric/asymmetric; the
``measured`` COP law needs a subject's data and has no atlas), a grid of cases over the walking
range is solved from a cold start (apex-height scan, no atlas) and every solved, verified gait
is stored (:func:`slipfit.ocp.atlas.add_results`).  Run::

    python tools/build_atlas.py [--out DIR] [--workers 2] [--only tan-angle-sym ...]

Grid (non-dimensional, SPEC section 1): k~ in 10-48 (symmetric) or 12-35 with a leg-stiffness
ratio 0.75-1.33 (asymmetric; 15-25 and 0.8-1.25 for a moving COP, whose apex speed the
periodicity fixes), touchdown angle 16-25 deg (or VBLA rho 0.15-0.45), apex speed 0.25-0.40,
each COP-law parameter at its default plus two values at the central point.
"""
from __future__ import annotations

import argparse
import itertools
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

LAW_VALUES = {"d": (0.08, 0.25), "n_gamma": (2.1, 3.0), "u_td": (-0.3, 0.3), "mu": (-0.3, 0.6)}


def grid(cop: str, td: str, symmetric: bool) -> list[dict]:
    from slipfit.models.laws import COP_LAWS

    angles = [{"td_angle": math.radians(a)} for a in (16, 19, 22, 25)] if td == "angle" else \
        [{"rho": r} for r in (0.15, 0.2, 0.25, 0.3, 0.35, 0.45)]
    speeds = (0.25, 0.32, 0.40)
    law = COP_LAWS[cop]
    out = []
    if symmetric:
        for k, ang, v in itertools.product((10, 15, 22, 32, 48), angles, speeds):
            out.append({"k": k, **ang, "_v": v})
    elif not COP_LAWS[cop].vx_independent(False):
        for k, r, ang, v in itertools.product((12, 20, 35), (0.75, 1.0, 1.33),
                                              angles if td == "angle" else angles[::2], speeds):
            out.append({"k": {"R": k, "L": k * r}, **ang, "_v": v})
    else:  # a moving COP: the apex speed is free (periodicity fixes it), each solve is dearer
        for k, r, ang in itertools.product((15, 25), (0.8, 1.0, 1.25), angles[::2]):
            out.append({"k": {"R": k, "L": k * r}, **ang, "_v": 0.32})
    centre = {"k": 22 if symmetric else {"R": 20, "L": 20}, **angles[len(angles) // 2], "_v": 0.32}
    for p in law.params:
        for val in LAW_VALUES.get(p.name, ()):
            out.append({**centre, p.name: val})
    return [{"model": {"cop": cop, "touchdown": td, "legs": ["R", "L"], "symmetric": symmetric},
             "params": {k: v for k, v in g.items() if k != "_v"}, "apex_speed": g["_v"]} for g in out]


def solve_one(case: dict) -> dict | None:
    from slipfit.ocp import atlas
    from slipfit.ocp.solve import GaitProblem

    try:
        prob = GaitProblem(case)
        res = prob.solve_once(use_atlas=False)
    except ValueError:
        return None
    return atlas.entry_of(res) if res.solved else None


def main() -> None:
    from slipfit.models.laws import COP_LAWS, TOUCHDOWN_LAWS
    from slipfit.models.params import ModelConfig
    from slipfit.ocp import atlas

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(atlas.PACKAGE_DIR))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=None, help="structure names to build")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    structures = [(c, t, s) for c in COP_LAWS if c != "measured" for t in TOUCHDOWN_LAWS
                  for s in (True, False)]
    with ProcessPoolExecutor(args.workers) as pool:
        for cop, td, sym in structures:
            cfg = ModelConfig(cop, td, ("R", "L"), sym)
            name = atlas.structure_name(cfg)
            if args.only and name not in args.only:
                continue
            t0 = time.perf_counter()
            cases = grid(cop, td, sym)
            entries = [e for e in pool.map(solve_one, cases, chunksize=4) if e is not None]
            atlas.write_entries(out / f"{name}.json", cfg, entries)
            print(f"{name:24s} {len(entries):4d}/{len(cases)} solved  {time.perf_counter() - t0:6.1f} s",
                  flush=True)


if __name__ == "__main__":
    main()
