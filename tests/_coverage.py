"""Interval coverage on subjects of the INDEPENDENT walker (tests/_indep_walker.py) with noise
(issue #14): each replicate multiplies every target and the walking speed by (1 + c eps),
eps ~ N(0, 1) independent, refits, and asks whether the 90 % intervals hold the truth."""
from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from slipfit.fits.fitting.fit import fit

from _indep_walker import Leg, subject

#: (legs, apex leg, walker options, fit model, start params, free, truth, targets)
LAWS: dict[str, dict[str, Any]] = {
    "fixed+vbla": dict(
        legs={"R": Leg(k=22.0, cop="fixed", touchdown="vbla", rho=0.3)} , apex="R",
        walker=dict(vx=0.35, guess=(0.0, 0.97)),
        model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
        params={"k": 16.0, "rho": 0.2}, truth={"k": 22.0, "rho": 0.3},
        targets=("step_length", "single_support", "double_support", "cadence")),
    "tan": dict(
        legs={"R": Leg(k=20.0, td_angle=0.35, cop="tan", d=0.15, n_gamma=3.0)}, apex="R",
        walker=dict(vx=0.35, guess=(0.0, 0.97)),
        model={"cop": "tan", "symmetric": True},
        params={"k": 15.0, "td_angle": 0.3, "d": 0.1, "n_gamma": 3.0},
        truth={"k": 20.0, "td_angle": 0.35, "d": 0.15},
        targets=("step_length", "single_support", "double_support", "cadence", "cop_displacement")),
    "omega2": dict(
        legs={"MP": Leg(k=24.0, td_angle=0.33, cop="omega2", mu=0.15),
              "LP": Leg(k=25.5, td_angle=0.35, cop="omega2", mu=0.20)}, apex="MP",
        walker=dict(vx=0.30, guess=(0.0, 0.96, 24.0), free_param=("MP", "k")),
        model={"cop": "omega2", "symmetric": False},
        params={"k": {"MP": 22.0, "LP": 28.0}, "td_angle": {"MP": 0.31, "LP": 0.38},
                "mu": {"MP": 0.15, "LP": 0.20}},
        truth={"k.MP": None, "k.LP": 25.5, "td_angle.MP": 0.33, "td_angle.LP": 0.35},
        targets=("step_length", "single_support", "double_support", "cadence")),
}


def clean_subject(law: str) -> tuple[dict, dict[str, float]]:
    """The noise-free subject of ``law`` and the true values of its free quantities."""
    spec = LAWS[law]
    legs = spec["legs"] if len(spec["legs"]) == 2 else {"R": spec["legs"]["R"], "L": spec["legs"]["R"]}
    subj, tr = subject(legs, spec["apex"], grf=False, targets=spec["targets"], **spec["walker"])
    subj.update(model=spec["model"], params=copy.deepcopy(spec["params"]))
    truth = {k: (v if v is not None else legs[k.partition(".")[2]].k) for k, v in spec["truth"].items()}
    return subj, truth


def noisy(subj: dict, rel_sd: float, rng: np.random.Generator) -> dict:
    """A copy of ``subj`` with every target value and the walking speed times (1 + rel_sd eps)."""
    out = copy.deepcopy(subj)
    for name, value in out["targets"].items():
        if isinstance(value, dict):
            out["targets"][name] = {leg: v * (1 + rel_sd * rng.standard_normal()) for leg, v in value.items()}
        else:
            out["targets"][name] = value * (1 + rel_sd * rng.standard_normal())
    out["speed_mps"] = out["speed_mps"] * (1 + rel_sd * rng.standard_normal())
    return out


def coverage(law: str, n: int = 40, rel_sd: float = 0.02, seed: int = 1,
             level: float = 0.9) -> dict[str, Any]:
    """Refit ``n`` noisy replicates of ``law``; per free quantity the share of replicates whose
    interval holds the truth (and the pooled share), the solved count and the median SE."""
    subj, truth = clean_subject(law)
    unc = {"noise_pct": 100 * rel_sd, "level": level}
    base = fit(subj, free=list(truth), starts=1, identifiability=False, stability="off",
               uncertainty=unc)
    assert base.solved, base.message
    rng = np.random.default_rng(seed)
    hits = {k: 0 for k in truth}
    se = {k: [] for k in truth}
    est = {k: [] for k in truth}
    speed: list[tuple[float, float]] = []  # (fitted walking speed, its SE), m/s
    solved = 0
    for _ in range(n):
        res = fit(noisy(subj, rel_sd, rng), free=list(truth), starts=1, identifiability=False,
                  stability="off", uncertainty=unc, warm=base)
        if not res.solved or not res.uncertainty.get("available"):
            continue
        solved += 1
        for k, v in truth.items():
            p = res.uncertainty["params"][k]
            se[k].append(p["se"])
            est[k].append(p["value"])
            hits[k] += int(p["lower"] <= v <= p["upper"])
        sp = res.uncertainty["si"]["outputs"]["speed"]
        speed.append((sp["value"], sp["se"]))
    per = {k: hits[k] / max(solved, 1) for k in truth}
    return {"law": law, "n": n, "solved": solved, "coverage": per,
            "pooled": sum(hits.values()) / max(solved * len(truth), 1),
            "median_se": {k: float(np.median(v)) if v else None for k, v in se.items()},
            "estimates": est, "speed": speed, "truth": truth}


if __name__ == "__main__":  # python tests/_coverage.py [law ...]: the 40-replicate study
    import sys
    import time

    for law in sys.argv[1:] or list(LAWS):
        t = time.perf_counter()
        r = coverage(law)
        print(f"{law}: {r['solved']}/{r['n']} solved, pooled coverage {100 * r['pooled']:.1f} %, "
              + ", ".join(f"{k} {100 * v:.0f} %" for k, v in r["coverage"].items())
              + f" ({time.perf_counter() - t:.0f} s)")
